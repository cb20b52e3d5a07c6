// The navigation environment: observation layout and window, rewards, episode ends, masks,
// sensor denial, reproducibility, a target given mid-episode (set_target).

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "maskrl/environment.hpp"
#include "maskrl/envs/nav/nav_env.hpp"
#include "maskrl/random.hpp"

using namespace maskrl::envs::nav;

static_assert(maskrl::MaskedEnvironment<NavEnv>);
static_assert(maskrl::ReportsSuccess<NavEnv>);
static_assert(NavEnv::observation_size == 48);
static_assert(NavEnv::action_count == 5);

namespace {

using Obs = std::array<float, NavEnv::observation_size>;

// An empty corridor map: the robot in (3, 6) heading `yaw`, the target `k` cells ahead.
Map open_corridor(double yaw, int k = 1) {
    Map m;
    m.kind = MapKind::corridor;
    m.difficulty = {MapKind::corridor, 0, k, k};
    m.robot_cell = corridor_start;
    m.robot_yaw = yaw;
    m.target_cell = {3, corridor_start.row - k};
    return m;
}

NavConfig quiet(NavConfig c = {}) {
    c.sonar_noise = false;
    return c;
}

MaskInputs inputs_of(const NavEnv& env) {
    MaskInputs in;
    in.readings = env.sonar_readings();
    in.touch_left = env.touch().left;
    in.touch_right = env.touch().right;
    in.wheel_left = static_cast<float>(env.wheel_speeds().left);
    in.wheel_right = static_cast<float>(env.wheel_speeds().right);
    in.target_angle = static_cast<float>(env.target_angle());
    return in;
}

int random_allowed(maskrl::Rng& rng, maskrl::Mask<5> mask) {
    for (;;) {
        const int a = static_cast<int>(rng.below(5));
        if (mask[a]) return a;
    }
}

}  // namespace

TEST_CASE("nav env: the observation after reset is all zeros") {
    NavEnv env(quiet());
    Obs obs;
    obs.fill(7.0f);
    env.reset(5, obs);
    for (float v : obs) CHECK(v == 0.0f);
    CHECK(env.episode().steps == 0);
    CHECK_FALSE(env.episode().done());
    CHECK(env.wheel_speeds() == WheelSpeeds{});
    CHECK(env.pose() == env.map().robot_pose());
    CHECK(env.target() == env.map().target());
    CHECK(env.initial_distance() == doctest::Approx(length(env.target() - env.pose().position)));
    // Wheels at rest: the advanced mask forbids backward; "no action" is always allowed.
    CHECK_FALSE(env.action_mask()[backward]);
    CHECK(env.action_mask()[no_action]);
}

TEST_CASE("nav env: observation frame layout") {
    NavEnv env(quiet({.mask = MaskKind::none}));
    Obs obs;
    env.reset(open_corridor(std::numbers::pi / 2, 4), 1, obs);
    const maskrl::StepResult r = env.step(forward, obs);
    CHECK(r.reward == 0.0f);  // first step
    for (int i = 0; i < NavEnv::frame_size; ++i) CHECK(obs[static_cast<std::size_t>(i)] == 0.0f);
    const float* f = obs.data() + NavEnv::frame_size;
    CHECK(f[NavEnv::distance_index] ==
          doctest::Approx(env.distance_to_target() / env.initial_distance()));
    CHECK(f[NavEnv::distance_index] < 1.0f);
    CHECK(f[NavEnv::angle_index] == doctest::Approx(env.target_angle() / std::numbers::pi));
    CHECK(f[NavEnv::wheel_left_index] == 0.25f);
    CHECK(f[NavEnv::wheel_right_index] == 0.25f);
    CHECK(f[NavEnv::touch_left_index] == 0.0f);
    CHECK(f[NavEnv::touch_right_index] == 0.0f);
    for (int a = 0; a < 5; ++a) CHECK(f[NavEnv::action_index + a] == (a == forward ? 1.0f : 0.0f));
    for (int i = 0; i < sonar_count; ++i)
        CHECK(f[NavEnv::sonar_index + i] ==
              doctest::Approx(1.0f - env.sonar_readings()[static_cast<std::size_t>(i)] / 100.0f));
    // The corridor walls are 0.75 m to each side: sensors 0 and 12 see them at 90 deg.
    CHECK(env.sonar_readings()[0] == doctest::Approx(100.0 * (0.75 - 0.0)).epsilon(1e-3));
    CHECK(f[NavEnv::sonar_index + 6] == 0.0f);  // nothing within 1 m ahead
    env.step(turn_left, obs);
    CHECK(f[NavEnv::wheel_left_index] == 0.0f);
    CHECK(f[NavEnv::wheel_right_index] == 0.5f);
    CHECK(f[NavEnv::action_index + turn_left] == 1.0f);
    CHECK(f[NavEnv::action_index + forward] == 0.0f);
}

TEST_CASE("nav env: the first half of the observation is the frame 31 steps back") {
    NavEnv env;
    Obs obs;
    env.reset(11, obs);
    std::vector<std::vector<float>> frames(1, std::vector<float>(NavEnv::frame_size, 0.0f));
    maskrl::Rng rng(3);
    for (int k = 1; k <= 120; ++k) {
        env.step(random_allowed(rng, env.action_mask()), obs);
        const auto now = env.current_frame();
        frames.emplace_back(now.begin(), now.end());
        for (int i = 0; i < NavEnv::frame_size; ++i) {
            const auto u = static_cast<std::size_t>(i);
            CHECK(obs[u + NavEnv::frame_size] == frames[static_cast<std::size_t>(k)][u]);
            const float past = k > NavEnv::frame_lag
                                   ? frames[static_cast<std::size_t>(k - NavEnv::frame_lag)][u]
                                   : 0.0f;
            CHECK(obs[u] == past);
        }
    }
}

TEST_CASE("nav env: same seed, same episode") {
    NavEnv a, b;
    Obs oa, ob;
    a.reset(77, oa);
    b.reset(77, ob);
    maskrl::Rng rng(1);
    for (int k = 0; k < 500; ++k) {
        const int action = random_allowed(rng, a.action_mask());
        REQUIRE(a.action_mask() == b.action_mask());
        const maskrl::StepResult ra = a.step(action, oa), rb = b.step(action, ob);
        REQUIRE(ra.reward == rb.reward);
        REQUIRE(oa == ob);
        REQUIRE(a.pose() == b.pose());
    }
    NavEnv c, d;
    Obs oc;
    c.reset(78, oc);
    d.reset(77, oc);
    CHECK_FALSE(c.pose() == d.pose());
}

TEST_CASE("nav env: reaching the target terminates with success") {
    NavEnv env(quiet({.mask = MaskKind::none}));
    Obs obs;
    env.reset(open_corridor(std::numbers::pi / 2, 1), 1, obs);
    for (int i = 0; i < 4; ++i) env.step(forward, obs);
    maskrl::StepResult r;
    int steps = 4;
    while (!(r = env.step(no_action, obs)).terminated) {
        REQUIRE_FALSE(r.truncated);
        ++steps;
        REQUIRE(steps < 1000);
    }
    ++steps;
    CHECK(env.success());
    CHECK(env.episode().outcome == EpisodeOutcome::reached_target);
    CHECK(env.episode().steps == steps);
    CHECK(env.distance_to_target() < 0.1);
    CHECK(env.last_reward_terms().reach ==
          doctest::Approx(1.0 - 0.5 * steps / static_cast<double>(training_step_limit)));
    CHECK(r.reward > 900.0f);
    CHECK(r.truncated == false);
    CHECK(env.episode().collision_steps == 0);
}

TEST_CASE("nav env: the collision-step limit terminates, the step limit truncates") {
    SUBCASE("training: 50 steps in contact end the episode (termination)") {
        NavEnv env(quiet({.collision_step_limit = 50, .mask = MaskKind::none}));
        Obs obs;
        env.reset(open_corridor(0.0), 1, obs);  // facing the corridor wall at x = 0.75
        for (int i = 0; i < 4; ++i) env.step(forward, obs);
        maskrl::StepResult r;
        int guard = 0;
        while (!((r = env.step(no_action, obs)).terminated || r.truncated)) REQUIRE(++guard < 2000);
        CHECK(r.terminated);
        CHECK_FALSE(r.truncated);
        CHECK_FALSE(env.success());
        CHECK(env.episode().outcome == EpisodeOutcome::collision_limit);
        CHECK(env.episode().collision_steps == 50);
        CHECK(env.touch().left);
        CHECK(env.touch().right);
        CHECK(obs[NavEnv::frame_size + NavEnv::touch_left_index] == 1.0f);
        CHECK(env.last_reward_terms().collision == -1.0);
    }
    SUBCASE("step limit: truncation, outcome timeout") {
        NavEnv env(quiet({.step_limit = 100}));
        Obs obs;
        env.reset(open_corridor(std::numbers::pi / 2, 6), 1, obs);
        for (int k = 1; k <= 100; ++k) {
            const maskrl::StepResult r = env.step(no_action, obs);
            CHECK_FALSE(r.terminated);
            CHECK(r.truncated == (k == 100));
        }
        CHECK(env.episode().outcome == EpisodeOutcome::timeout);
        CHECK_FALSE(env.success());
    }
    SUBCASE("evaluation: no ending on contact, 1 point lost per contact step") {
        NavConfig c = quiet(NavConfig::evaluation());
        c.mask = MaskKind::none;
        c.step_limit = 1500;
        NavEnv env(c);
        Obs obs;
        env.reset(open_corridor(0.0), 1, obs);
        for (int i = 0; i < 4; ++i) env.step(forward, obs);
        maskrl::StepResult r;
        while (!((r = env.step(no_action, obs)).terminated || r.truncated)) {
        }
        CHECK(r.truncated);
        CHECK(env.episode().outcome == EpisodeOutcome::timeout);
        CHECK(env.episode().collision_steps > 500);
        CHECK(env.episode().total_reward == doctest::Approx(-env.episode().collision_steps));
    }
}

TEST_CASE("nav env: a robot that never moves earns 0 a step facing the target, -1 if not") {
    // The authors' training reward has a fixed point in doing nothing: at rest d stays 1 (the
    // initial distance), so the distance term is -1, and the angle term is +1 while the target
    // lies inside the facing cone, 0 otherwise; with every sonar clear the sum is exactly 0
    // facing the target and -1 away from it, for as long as the episode lasts.
    const auto rewards_at_rest = [](double yaw) {
        NavEnv env(quiet());
        Obs obs;
        env.reset(open_corridor(yaw, 6), 1, obs);
        std::vector<float> rewards;
        for (int k = 0; k < 300; ++k) {
            const maskrl::StepResult r = env.step(no_action, obs);
            REQUIRE_FALSE((r.terminated || r.truncated));
            rewards.push_back(r.reward);
        }
        CHECK(env.pose() == env.map().robot_pose());
        CHECK(env.last_reward_terms().sensors == 0.0);
        return rewards;
    };
    const std::vector<float> facing = rewards_at_rest(std::numbers::pi / 2);
    const std::vector<float> away = rewards_at_rest(-std::numbers::pi / 2);
    CHECK(facing.front() == 0.0f);  // the first step's reward is 0 in any case
    CHECK(away.front() == 0.0f);
    for (std::size_t k = 1; k < facing.size(); ++k) {
        CHECK(facing[k] == 0.0f);
        CHECK(away[k] == -1.0f);
    }
}

TEST_CASE("nav env: the mask is the selected mask of what the agent senses, once per step") {
    for (MaskKind kind : {MaskKind::none, MaskKind::simple, MaskKind::advanced}) {
        CAPTURE(to_string(kind));
        NavEnv env({.difficulty = {MapKind::random, 25, 5, 12}, .mask = kind});
        Obs obs;
        maskrl::Rng rng(9);
        env.reset(4, obs);
        LatchFlags flags;
        for (int k = 0; k < 3000; ++k) {
            if (k > 0) {
                const maskrl::StepResult r = env.step(random_allowed(rng, env.action_mask()), obs);
                if (r.terminated || r.truncated) {
                    env.reset(rng(), obs);
                    flags = {};
                }
            }
            const MaskInputs in = inputs_of(env);
            maskrl::Mask<5> expected;
            if (kind == MaskKind::simple) expected = simple_mask(in);
            if (kind == MaskKind::advanced) expected = advanced_mask(in, flags);
            REQUIRE(env.action_mask() == expected);
            REQUIRE(env.action_mask() == expected);  // asking again changes nothing
            if (kind == MaskKind::advanced) REQUIRE(env.latch_flags() == flags);
        }
    }
}

TEST_CASE("nav env: sensor denial") {
    SUBCASE("every sonar denied reads 100, observed as 0") {
        NavConfig c = quiet({.mask = MaskKind::none});
        for (int i = 0; i < sonar_count; ++i) c.denied_sonars.push_back(i);
        NavEnv env(c);
        Obs obs;
        env.reset(open_corridor(0.0), 1, obs);
        for (int i = 0; i < 4; ++i) env.step(forward, obs);
        for (int k = 0; k < 600; ++k) env.step(no_action, obs);  // pressed against the wall
        CHECK(env.touch().left);
        for (float v : env.sonar_readings()) CHECK(v == 100.0f);
        for (int i = 0; i < sonar_count; ++i)
            CHECK(obs[static_cast<std::size_t>(NavEnv::frame_size + NavEnv::sonar_index + i)] ==
                  0.0f);
        CHECK(env.sonar_echoes()[6].echo);  // the physics still saw the wall
    }
    SUBCASE("touch sensors off read 0 while pushing into a wall") {
        NavEnv env(quiet({.mask = MaskKind::none, .deny_touch = true}));
        Obs obs;
        env.reset(open_corridor(0.0), 1, obs);
        for (int i = 0; i < 4; ++i) env.step(forward, obs);
        for (int k = 0; k < 600; ++k) env.step(no_action, obs);
        CHECK(env.last_move().blocked);
        CHECK_FALSE(env.touch().left);
        CHECK_FALSE(env.touch().right);
        CHECK(env.episode().collision_steps == 0);
        CHECK(obs[NavEnv::frame_size + NavEnv::touch_left_index] == 0.0f);
    }
    SUBCASE("a random half, drawn anew each episode") {
        NavEnv env({.denied_sonars = {0}, .random_denied_sonars = random_half_of_sonars});
        Obs obs;
        std::vector<std::array<bool, sonar_count>> seen;
        for (std::uint64_t seed = 0; seed < 10; ++seed) {
            env.reset(seed, obs);
            const auto& denied = env.denied_sonars();
            const int n = static_cast<int>(std::count(denied.begin(), denied.end(), true));
            CHECK(n >= random_half_of_sonars);
            CHECK(n <= random_half_of_sonars + 1);
            CHECK(denied[0]);
            for (int i = 0; i < sonar_count; ++i)
                if (denied[static_cast<std::size_t>(i)])
                    CHECK(env.sonar_readings()[static_cast<std::size_t>(i)] == 100.0f);
            seen.push_back(denied);
        }
        std::sort(seen.begin(), seen.end());
        CHECK(std::unique(seen.begin(), seen.end()) - seen.begin() > 5);
    }
}

TEST_CASE("nav env: maps from the difficulty, a sampler, or a given list") {
    NavEnv env;
    Obs obs;
    env.set_difficulty(training_curriculum[3].difficulty);
    env.reset(1, obs);
    CHECK(env.map().kind == MapKind::corridor);
    CHECK(env.map().difficulty == training_curriculum[3].difficulty);

    int calls = 0;
    env.config().difficulty_sampler = [&](maskrl::Rng& rng) {
        ++calls;
        return evaluation_sets[static_cast<std::size_t>(rng.below(6))].difficulty;
    };
    for (std::uint64_t s = 0; s < 5; ++s) env.reset(s, obs);
    CHECK(calls == 5);

    const std::vector<Map> maps = evaluation_maps(2024);
    env.reset(maps[250], 3, obs);
    CHECK(env.map().robot_cell == maps[250].robot_cell);
    CHECK(env.pose() == maps[250].robot_pose());
    CHECK(env.target() == maps[250].target());
    for (float v : obs) CHECK(v == 0.0f);
}

TEST_CASE("nav env: episode totals and reward bookkeeping") {
    NavEnv env;
    Obs obs;
    env.reset(21, obs);
    maskrl::Rng rng(21);
    double total = 0.0;
    for (int k = 0; k < 400; ++k) {
        const maskrl::StepResult r = env.step(random_allowed(rng, env.action_mask()), obs);
        if (k == 0) CHECK(r.reward == 0.0f);
        total += r.reward;
    }
    CHECK(env.episode().steps == 400);
    CHECK(env.episode().total_reward == doctest::Approx(total).epsilon(1e-4));
    CHECK(env.min_distance() <= env.initial_distance());
}

TEST_CASE("nav env: set_target gives the agent a target as at the start of an episode") {
    Map map;
    map.robot_cell = {3, 3};
    map.robot_yaw = 0.0;
    map.target_cell = {3, 0};
    NavConfig config = NavConfig::evaluation();
    config.sonar_noise = false;
    config.end_at_target = false;
    NavEnv env(config);
    std::array<float, NavEnv::observation_size> obs{};
    env.reset(map, 1, obs);
    std::vector<Pose> poses{env.pose()};
    for (int k = 0; k < 40; ++k) {
        env.step(k % 3 == 0 ? turn_left : forward, obs);
        poses.push_back(env.pose());
    }
    const Vec2 goal{1.0, -0.5};
    env.set_target(goal, obs);
    const double d0 = length(goal - env.pose().position);
    CHECK(env.initial_distance() == doctest::Approx(d0));
    CHECK(env.target() == goal);
    // Current frame: d = 1, a = the angle to the new target over pi.
    const int now = NavEnv::frame_size;
    CHECK(obs[now + NavEnv::distance_index] == doctest::Approx(1.0));
    CHECK(obs[now + NavEnv::angle_index] ==
          doctest::Approx(env.target_angle() / std::numbers::pi).epsilon(1e-6));
    // The frame 31 steps back is measured from the pose the robot had then.
    const Pose then = poses[40 - NavEnv::frame_lag];
    const Vec2 rel = goal - then.position;
    CHECK(obs[NavEnv::distance_index] ==
          doctest::Approx(std::min(1.0, length(rel) / d0)).epsilon(1e-6));
    CHECK(obs[NavEnv::angle_index] ==
          doctest::Approx(wrap_angle(std::atan2(rel.y, rel.x) - then.yaw) / std::numbers::pi)
              .epsilon(1e-6));
    // A refined target keeps the normalisation.
    env.set_target(goal + Vec2{0.02, 0.0}, obs, TargetUpdate::refined);
    CHECK(env.initial_distance() == doctest::Approx(d0));
    // The advanced mask is recomputed for the new target angle. Nothing is within sonar range
    // here, so a target straight ahead forbids both turns, and one to the left forbids right.
    const Pose p = env.pose();
    env.set_target(p.position + 1.0 * unit(p.yaw), obs);
    CHECK_FALSE(env.action_mask()[turn_left]);
    CHECK_FALSE(env.action_mask()[turn_right]);
    env.set_target(p.position + 1.0 * unit(p.yaw + 1.5), obs);
    CHECK(env.action_mask()[turn_left]);
    CHECK_FALSE(env.action_mask()[turn_right]);
    // Without end_at_target, driving onto the target does not end the episode.
    env.set_target(env.pose().position + 0.05 * unit(env.pose().yaw), obs);
    env.step(no_action, obs);
    CHECK(env.distance_to_target() < reach_distance);
    CHECK_FALSE(env.episode().done());
}

TEST_CASE("nav env: decision_steps keeps the speeds for the further steps and sums the rewards") {
    // A random map walked with random actions by a 4-step env and, step by step, by a 1-step
    // env given the same action then "keep speeds": same poses, same summed rewards.
    NavConfig one = quiet();
    one.difficulty = training_curriculum[5].difficulty;
    NavConfig four = one;
    four.decision_steps = 4;
    NavEnv a(one), b(four);
    Obs oa{}, ob{};
    maskrl::Rng rng(8);
    int decisions = 0, short_decisions = 0;
    for (int episode = 0; episode < 3; ++episode) {
        a.reset(1234 + episode, oa);
        b.reset(1234 + episode, ob);
        while (!b.episode().done() && decisions < 3000) {
            const auto mask = b.action_mask();
            int action = static_cast<int>(rng.below(NavEnv::action_count));
            while (!mask.allowed(action)) action = (action + 1) % NavEnv::action_count;
            const long long before = b.episode().steps;
            const auto rb = b.step(action, ob);
            ++decisions;
            double sum = 0;
            auto ra = a.step(action, oa);
            sum += ra.reward;
            for (long long k = 1; k < b.episode().steps - before; ++k) {
                ra = a.step(no_action, oa);
                sum += ra.reward;
            }
            const long long taken = b.episode().steps - before;
            REQUIRE(taken >= 1);
            REQUIRE(taken <= 4);
            // a decision ends early only when the episode ends or the mask forbids its action
            if (taken < 4) {
                ++short_decisions;
                CHECK((b.episode().done() || !b.action_mask().allowed(action)));
            }
            CHECK(a.episode().steps == b.episode().steps);
            CHECK(a.pose().position.x == b.pose().position.x);
            CHECK(a.pose().yaw == b.pose().yaw);
            CHECK(rb.reward == doctest::Approx(sum).epsilon(1e-5));
            CHECK(rb.terminated == ra.terminated);
            CHECK(rb.truncated == ra.truncated);
            CHECK(ob == oa);
        }
    }
    CHECK(decisions > 100);
    CHECK(short_decisions > 0);  // the advanced mask stopped some near obstacles
}

TEST_CASE("nav env: progress shaping pays gamma * potential' - potential once per decision") {
    NavConfig plain = quiet();
    plain.difficulty = training_curriculum[5].difficulty;
    plain.decision_steps = 2;
    NavConfig shaped = plain;
    shaped.reward.progress = 100.0;
    shaped.reward.progress_gamma = 0.99;
    NavConfig undiscounted = shaped;
    undiscounted.reward.progress_gamma = 1.0;
    NavEnv a(plain), b(shaped), c(undiscounted);
    Obs oa{}, ob{}, oc{};
    maskrl::Rng rng(3);
    int terminated_episodes = 0;
    for (int episode = 0; episode < 40 && terminated_episodes < 3; ++episode) {
        a.reset(77 + episode, oa);
        b.reset(77 + episode, ob);
        c.reset(77 + episode, oc);
        double shaping_sum = 0;
        bool terminated = false;
        while (!a.episode().done()) {
            const double before = progress_potential(b.distance_to_target(), b.initial_distance());
            const auto mask = a.action_mask();
            int action = static_cast<int>(rng.below(NavEnv::action_count));
            while (!mask.allowed(action)) action = (action + 1) % NavEnv::action_count;
            const auto ra = a.step(action, oa);
            const auto rb = b.step(action, ob);
            const auto rc = c.step(action, oc);
            const double after =
                rb.terminated ? 0.0 : progress_potential(b.distance_to_target(), b.initial_distance());
            CHECK(rb.reward - ra.reward == doctest::Approx(100.0 * (0.99 * after - before)).epsilon(1e-4));
            CHECK(b.last_reward_terms().progress == doctest::Approx(0.99 * after - before));
            shaping_sum += rc.reward - ra.reward;
            terminated = rc.terminated;
        }
        // undiscounted, the shaping telescopes: an episode that terminates gets -potential(start)
        // in all, and the start potential is 0 (d = 1)
        if (terminated) {
            ++terminated_episodes;
            CHECK(shaping_sum == doctest::Approx(0.0).epsilon(1e-3).scale(100.0));
        }
    }
    CHECK(terminated_episodes > 0);
}

TEST_CASE("nav reward: the step cost adds -step_cost to each step, and 0 leaves the authors' sum") {
    RewardInputs in{.distance = 1.0, .initial_distance = 2.0, .step = 5, .step_limit = 100};
    in.readings.fill(100.0f);
    RewardWeights w;
    const RewardResult authors = step_reward(in, 1.5, w);
    w.step_cost = 0.01;
    const RewardResult costed = step_reward(in, 1.5, w);
    CHECK(costed.reward == doctest::Approx(authors.reward - 0.01));
    CHECK(costed.terms.step == -1.0);
    CHECK(RewardWeights::progress_shaping().distance == 0.0);
    CHECK(RewardWeights::progress_shaping().angle == 0.0);
}

TEST_CASE("nav masks: the stall escape forbids keeping speeds and carrying on the motion") {
    CHECK(continuing_action(1.0f, 1.0f) == forward);
    CHECK(continuing_action(0.25f, 0.5f) == forward);
    CHECK(continuing_action(-1.0f, -0.25f) == backward);
    CHECK(continuing_action(0.5f, -0.5f) == turn_right);
    CHECK(continuing_action(-0.25f, 0.25f) == turn_left);
    CHECK(continuing_action(0.0f, 0.0f) == no_action);
    MaskInputs in;
    in.wheel_left = -0.5f;
    in.wheel_right = -1.0f;
    const auto m = stall_escape_mask(in);
    CHECK_FALSE(m.allowed(no_action));
    CHECK_FALSE(m.allowed(backward));
    CHECK(m.allowed(forward));
    CHECK(m.allowed(turn_left));
    CHECK(m.allowed(turn_right));
}

TEST_CASE("nav env: a robot stalled for 31 steps gets the stall escape, only when it is on") {
    // Pressed on the corridor wall ahead with the wheels at full speed, the robot stops moving;
    // 31 steps later its frames agree on distance and angle.
    for (bool escape : {false, true}) {
        CAPTURE(escape);
        NavConfig c = quiet({.collision_step_limit = 0, .mask = MaskKind::none});
        c.stall_escape = escape;
        NavEnv env(c);
        Obs obs;
        env.reset(open_corridor(0.0), 1, obs);  // facing the corridor wall at x = 0.75
        for (int i = 0; i < 4; ++i) env.step(forward, obs);
        int steps = 0;
        while (!env.last_move().blocked) {
            REQUIRE(++steps < 2000);
            env.step(no_action, obs);
        }
        // not yet: the frame 31 steps back still saw the robot moving
        CHECK(env.action_mask().allowed(no_action));
        for (int i = 0; i < NavEnv::frame_lag + 1; ++i) env.step(no_action, obs);
        REQUIRE(obs[NavEnv::distance_index] == obs[NavEnv::frame_size + NavEnv::distance_index]);
        const auto m = env.action_mask();
        CHECK(m.allowed(no_action) == !escape);
        CHECK(m.allowed(forward) == !escape);
        CHECK(m.allowed(backward));
        // backing off moves the robot: the escape ends with the stall
        env.step(backward, obs);
        for (int i = 0; i < 8; ++i) env.step(backward, obs);
        CHECK(env.action_mask().allowed(no_action));
    }
}
