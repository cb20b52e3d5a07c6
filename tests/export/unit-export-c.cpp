// The exported C policy (maskrl::export_c through `maskrl-nav export --format c`, generated from
// the shipped agent at build time and compiled as C99 with -Wall -Wextra -Werror -pedantic)
// against the library: the same actions on the states of evaluation episodes, the C mask and
// frame buffer against the simulator's, and never an action outside the mask.
#include <doctest/doctest.h>

#include <algorithm>
#include <cctype>
#include <cfloat>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include <maskrl/checkpoint.hpp>
#include <maskrl/distribution.hpp>
#include <maskrl/envs/cue_corridor.hpp>
#include <maskrl/envs/nav/map.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/export_c.hpp>
#include <maskrl/recurrent_policy.hpp>

#include "../nav/conformance_cases.hpp"
#include "agent.hpp"
#include "evaluate.hpp"
#include "export_nav_c.hpp"
#include "grid_policies.hpp"

extern "C" {
#include "cue_gru.h"
#include "cue_gru_q8.h"
#include "grid10.h"
#include "grid10_q8.h"
#include "grid24.h"
#include "grid24_q8.h"
#include "gru_normalized.h"
#include "odd_pool.h"
#include "odd_pool_q8.h"
#include "relu_raw_q8.h"
#include "single_layer.h"
#include "single_raw.h"
#include "nav_policy.h"
#include "nav_policy_q8.h"
#include "nav_robot.h"
#include "nav_small.h"
#include "nav_small_q8.h"
}

using namespace nav_example;
namespace nav = maskrl::envs::nav;

namespace {

/// States of sampled-action episodes of the shipped agent (the first 300 steps of each) on maps
/// of all six evaluation sets in turn (seeds from 777, not the protocol's), with their masks;
/// the C mask (with the stall escape) and frame buffer run beside the whole episodes.
struct Recorded {
    std::vector<std::array<float, nav::NavEnv::observation_size>> observations;
    std::vector<std::array<unsigned char, nav::action_count>> masks;
    long long mask_differences = 0, frame_differences = 0, stalls = 0;
    double largest_frame_error = 0;
};

Recorded record(const maskrl::ActorCritic& policy, int states,
                nav::MaskKind mask_kind = nav::MaskKind::advanced) {
    Recorded r;
    NavEvaluateOptions o;
    o.mask = mask_kind;
    o.stall_escape = true;  // the C mask with the escape against the simulator's
    const int c_mask_kind = mask_kind == nav::MaskKind::advanced ? NAV_MASK_ADVANCED
                            : mask_kind == nav::MaskKind::simple ? NAV_MASK_SIMPLE
                                                                 : NAV_MASK_NONE;
    nav::NavEnv env(evaluation_config(o));
    std::array<float, nav::NavEnv::observation_size> obs{};
    std::array<unsigned char, nav::action_count> c_mask{};
    std::array<bool, nav::action_count> mask{};
    float c_obs[NAV_OBSERVATIONS];
    for (int k = 0; static_cast<int>(r.observations.size()) < states; ++k) {
        // episode k: a map of evaluation set k % 6, from a plan of one map per set
        EvaluationPlan plan(777 + static_cast<std::uint64_t>(k / 6), 1);
        for (int skip = 0; skip < k % 6; ++skip) (void)plan.next();
        auto [map, rng] = plan.next();
        env.reset(map, rng.split(), obs);
        nav_latch latch{0, 0};
        nav_frames frames;
        nav_frames_reset(&frames);
        // the episode's first mask, from the sensors read at reset
        const auto sensors = [&] {
            nav_sensors s{};
            for (int i = 0; i < NAV_SONARS; ++i) s.readings[i] = env.sonar_readings()[i];
            s.touch_left = env.touch().left;
            s.touch_right = env.touch().right;
            s.wheel_left = static_cast<float>(env.wheel_speeds().left);
            s.wheel_right = static_cast<float>(env.wheel_speeds().right);
            s.target_angle = static_cast<float>(env.target_angle());
            return s;
        };
        for (int step = 0; !env.episode().done(); ++step) {
            r.stalls += nav_stalled(&frames, static_cast<float>(env.wheel_speeds().left),
                                  static_cast<float>(env.wheel_speeds().right));
            const nav_sensors s = sensors();
            nav_agent_mask(&s, &latch, &frames, c_mask_kind, 1, c_mask.data());
            const auto m = env.action_mask();
            for (int a = 0; a < nav::action_count; ++a) {
                mask[a] = m.allowed(a);
                r.mask_differences += (c_mask[a] != 0) != mask[a];
            }
            nav_observation(&frames, c_obs);
            for (int k = 0; k < NAV_OBSERVATIONS; ++k) {
                const double e = std::abs(static_cast<double>(c_obs[k]) - obs[k]);
                r.largest_frame_error = std::max(r.largest_frame_error, e);
                r.frame_differences += e != 0.0;  // bit for bit: nav_stalled compares frames exactly
            }
            if (step < 300 && static_cast<int>(r.observations.size()) < states) {
                r.observations.push_back(obs);
                std::array<unsigned char, nav::action_count> allowed{};
                for (int a = 0; a < nav::action_count; ++a) allowed[a] = mask[a];
                r.masks.push_back(allowed);
            }
            const int action = policy.act_sampled(obs, mask, rng);
            env.step(action, obs);
            nav_frames_push(&frames, static_cast<float>(std::clamp(
                                         env.distance_to_target() / env.initial_distance(), 0.0, 1.0)),
                            env.target_angle(),
                            static_cast<float>(env.wheel_speeds().left),
                            static_cast<float>(env.wheel_speeds().right), env.touch().left,
                            env.touch().right, action, env.sonar_readings().data());
        }
    }
    return r;
}

}  // namespace

TEST_CASE("export c: the C policy acts as the library's on 12 000 evaluation states") {
    const LoadedAgent agent = load_agent(default_agent_path());
    REQUIRE(agent.policy.mlp());
    const maskrl::ActorCritic& policy = *agent.policy.mlp();
    const Recorded r = record(policy, 12000);
    REQUIRE(r.observations.size() >= 12000);
    long long float_same = 0, int8_same = 0, outside = 0;
    double largest_logit_error = 0, largest_int8_error = 0;
    float logits[nav_policy_MASK_SIZE];
    std::array<bool, nav::action_count> mask{};
    for (std::size_t i = 0; i < r.observations.size(); ++i) {
        for (int a = 0; a < nav::action_count; ++a) mask[a] = r.masks[i][a] != 0;
        const int library = policy.act_greedy(r.observations[i], mask);
        int c_float = -1, c_int8 = -1;
        REQUIRE(nav_policy_act_greedy(r.observations[i].data(), r.masks[i].data(), &c_float) == 0);
        REQUIRE(nav_policy_q8_act_greedy(r.observations[i].data(), r.masks[i].data(), &c_int8) == 0);
        float_same += c_float == library;
        int8_same += c_int8 == library;
        outside += !mask[c_float] + !mask[c_int8];
        // sampling: a u just below 1 takes the last allowed choice, never a masked one
        const float u = 0.99999994f;
        int sampled = -1;
        REQUIRE(nav_policy_q8_act_sample(r.observations[i].data(), r.masks[i].data(), &u, &sampled) == 0);
        outside += !mask[sampled];
        nav_policy_logits(r.observations[i].data(), logits);
        maskrl::Matrix column(NAV_OBSERVATIONS, 1);
        for (int k = 0; k < NAV_OBSERVATIONS; ++k) column(k, 0) = r.observations[i][k];
        maskrl::MlpWorkspace ws;
        const maskrl::Matrix& lib = policy.actor().forward(column, ws);
        for (int a = 0; a < nav_policy_MASK_SIZE; ++a)
            largest_logit_error = std::max(largest_logit_error,
                                           std::abs(static_cast<double>(logits[a]) - lib(a, 0)));
        nav_policy_q8_logits(r.observations[i].data(), logits);
        for (int a = 0; a < nav_policy_MASK_SIZE; ++a)
            largest_int8_error = std::max(largest_int8_error,
                                          std::abs(static_cast<double>(logits[a]) - lib(a, 0)));
    }
    const double n = static_cast<double>(r.observations.size());
    MESSAGE("states ", r.observations.size(), ": float32 argmax equal ", float_same, ", int8 ",
            int8_same, " (", 100.0 * int8_same / n, " %), largest logit difference: float32 ",
            largest_logit_error, ", int8 ", largest_int8_error);
    CHECK(float_same == static_cast<long long>(r.observations.size()));
    CHECK(int8_same >= 0.99 * n);
    CHECK(outside == 0);
    CHECK(largest_logit_error < 1e-4);
    CHECK(largest_int8_error > 1e-3);  // the int8 products are really quantised
    // the C mask and frame buffer are the simulator's
    CHECK(r.mask_differences == 0);
    CHECK(r.frame_differences == 0);
    CHECK(r.stalls > 0);  // the escape was compared too
    MESSAGE("largest frame difference ", r.largest_frame_error, "; stalled steps ", r.stalls);
}

TEST_CASE("export c: nav_agent_mask applies the agent's mask kind, as the simulator does") {
    // an agent trained without a mask, or with the simple one, acts under that mask on the
    // robot too: nav_robot.h records the kind, nav_agent_mask applies it
    const LoadedAgent agent = load_agent(default_agent_path());
    REQUIRE(agent.policy.mlp());
    for (const nav::MaskKind kind :
         {nav::MaskKind::none, nav::MaskKind::simple, nav::MaskKind::advanced}) {
        const std::string name(nav::to_string(kind));
        INFO("mask " << name);
        const Recorded r = record(*agent.policy.mlp(), 3000, kind);
        CHECK(r.mask_differences == 0);
        const NavRobotC files = nav_robot_c(kind, 1, false);
        std::string macro = "NAV_MASK_" + name;
        for (char& c : macro) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
        CHECK(files.header.find("#define NAV_MASK_KIND " + macro + "\n") != std::string::npos);
    }
}

TEST_CASE("export c: the small agent's C policy acts as its library policy on the same states") {
    const LoadedAgent shipped = load_agent(default_agent_path());
    const LoadedAgent small = load_agent(std::string(MASKRL_SOURCE_DIR) + "/models/nav-small64.mrl");
    REQUIRE(small.policy.mlp());
    CHECK(small.policy.mlp()->actor().sizes() == std::vector<int>{48, 64, 64, 5});
    const maskrl::ActorCritic& policy = *small.policy.mlp();
    const Recorded r = record(*shipped.policy.mlp(), 12000);
    long long float_same = 0, int8_same = 0, outside = 0;
    std::array<bool, nav::action_count> mask{};
    for (std::size_t i = 0; i < r.observations.size(); ++i) {
        for (int a = 0; a < nav::action_count; ++a) mask[a] = r.masks[i][a] != 0;
        const int library = policy.act_greedy(r.observations[i], mask);
        int c_float = -1, c_int8 = -1;
        REQUIRE(nav_small_act_greedy(r.observations[i].data(), r.masks[i].data(), &c_float) == 0);
        REQUIRE(nav_small_q8_act_greedy(r.observations[i].data(), r.masks[i].data(), &c_int8) == 0);
        float_same += c_float == library;
        int8_same += c_int8 == library;
        outside += !mask[c_float] + !mask[c_int8];
    }
    const double n = static_cast<double>(r.observations.size());
    MESSAGE("small agent, states ", r.observations.size(), ": float32 argmax equal ", float_same,
            ", int8 ", int8_same, " (", 100.0 * int8_same / n, " %)");
    CHECK(float_same == static_cast<long long>(r.observations.size()));
    CHECK(int8_same >= 0.99 * n);
    CHECK(outside == 0);
}

TEST_CASE("export c: the C advanced mask gives the authors' answer on every conformance case") {
    // nav_robot.c's mask is a second implementation of nav::advanced_mask (in C, for the
    // robot): held to the same recorded cases as the library (tests/nav/unit-conformance.cpp)
    namespace conformance = maskrl::testing::conformance;
    const std::string path = conformance::case_file("MASKRL_MASK_CASES", "advanced-mask.csv");
    const std::vector<conformance::MaskCase> cases = conformance::read_mask_cases(path);
    REQUIRE(!cases.empty());
    std::size_t matching = 0;
    for (const conformance::MaskCase& c : cases) {
        nav_sensors s{};
        for (int i = 0; i < NAV_SONARS; ++i) s.readings[i] = c.inputs.readings[i];
        s.touch_left = c.inputs.touch_left;
        s.touch_right = c.inputs.touch_right;
        s.wheel_left = c.inputs.wheel_left;
        s.wheel_right = c.inputs.wheel_right;
        s.target_angle = c.inputs.target_angle;
        nav_latch latch{c.flags_before.left, c.flags_before.right};
        unsigned char mask[NAV_ACTIONS];
        nav_advanced_mask(&s, &latch, mask);
        bool same = (latch.left != 0) == c.flags_after.left &&
                    (latch.right != 0) == c.flags_after.right;
        for (int a = 0; a < NAV_ACTIONS; ++a) same = same && (mask[a] != 0) == c.expected.allowed(a);
        if (same)
            ++matching;
        else
            FAIL_CHECK(path << " line " << c.line << ": the C mask or latch differs");
    }
    MESSAGE(path << ": " << matching << " of " << cases.size() << " rows match");
    CHECK(matching == cases.size());
}

TEST_CASE("export c: a fully masked component is refused, the action left as it was") {
    const float observation[NAV_OBSERVATIONS] = {0};
    const unsigned char none[nav_policy_MASK_SIZE] = {0};
    int action = 42;
    CHECK(nav_policy_act_greedy(observation, none, &action) == -1);
    CHECK(nav_policy_q8_act_greedy(observation, none, &action) == -1);
    const float u = 0.5f;
    CHECK(nav_policy_act_sample(observation, none, &u, &action) == -1);
    CHECK(action == 42);
    unsigned char only_one[nav_policy_MASK_SIZE] = {0};
    only_one[NAV_TURN_RIGHT] = 1;
    CHECK(nav_policy_act_sample(observation, only_one, &u, &action) == 0);
    CHECK(action == NAV_TURN_RIGHT);
}

TEST_CASE("export c: a NaN or infinite observation is refused, the action left as it was") {
    const unsigned char all[nav_policy_MASK_SIZE] = {1, 1, 1, 1, 1};
    for (const float bad : {std::nanf(""), INFINITY, -INFINITY}) {
        float observation[NAV_OBSERVATIONS] = {0};
        observation[NAV_OBSERVATIONS - 1] = bad;
        int action = 42;
        CHECK(nav_policy_act_greedy(observation, all, &action) == -2);
        CHECK(nav_policy_q8_act_greedy(observation, all, &action) == -2);
        const float u = 0.5f;
        CHECK(nav_policy_act_sample(observation, all, &u, &action) == -2);
        CHECK(action == 42);
    }
}

TEST_CASE("export c: a non-finite logit of an allowed choice is refused, as the library does") {
    // single_raw: one dense layer (5 inputs, 4 actions), no statistics. The observation
    // FLT_MAX * sign(w_0i) is finite, and logit 0 is FLT_MAX * sum |w_0i|: infinite, as the
    // row of an orthogonal head has unit norm and so an absolute sum above 1 unless one-hot
    const grid_export::GridPolicy g = grid_export::make_single_layer();
    const auto w = g.policy.actor().weight(0);
    REQUIRE(w.rows() == 4);
    REQUIRE(w.cols() == 5);
    float observation[5];
    for (int i = 0; i < 5; ++i) observation[i] = w(0, i) < 0 ? -FLT_MAX : FLT_MAX;
    float logits[4];
    single_raw_logits(observation, logits);
    int bad = -1, good = -1;
    for (int a = 0; a < 4; ++a) (std::isfinite(logits[a]) ? good : bad) = a;
    REQUIRE(!std::isfinite(logits[0]));
    unsigned char mask[4] = {1, 1, 1, 1};
    int action = 42;
    CHECK(single_raw_act_greedy(observation, mask, &action) == -3);
    const float u = 0.5f;
    CHECK(single_raw_act_sample(observation, mask, &u, &action) == -3);
    CHECK(action == 42);
    // the library refuses the same logits
    maskrl::MaskedCategorical dist;
    maskrl::Matrix column(4, 1);
    for (int a = 0; a < 4; ++a) column(a, 0) = logits[a];
    const maskrl::MaskMatrix all = maskrl::MaskMatrix::Constant(4, 1, true);
    CHECK_THROWS_AS(dist.compute(column, all, std::vector<int>{4}), maskrl::NonFiniteError);
    // only the allowed choices count: masking the non-finite ones leaves a valid choice
    if (good >= 0) {
        for (int a = 0; a < 4; ++a) mask[a] = std::isfinite(logits[a]) ? 1 : 0;
        CHECK(single_raw_act_greedy(observation, mask, &action) == 0);
        CHECK(std::isfinite(logits[action]));
    }
}

TEST_CASE("export c: an infinite activation reaching an int8 layer gives -3, not undefined "
          "behaviour") {
    // relu_raw_q8: 5 raw inputs, 6 ReLU units, 4 actions, int8. The observation
    // FLT_MAX * sign(w_ri), for the hidden row r of the largest absolute sum, is finite and
    // overflows unit r to +infinity; quantising it for the next layer divided infinity by an
    // infinite scale and converted the NaN to int8 (undefined; on x86 it came out 0, and a
    // finite, meaningless action was returned)
    const maskrl::ActorCritic policy = grid_export::make_relu_pair();
    const auto w = policy.actor().weight(0);
    REQUIRE(w.rows() == 6);
    Eigen::Index row = 0;
    w.cwiseAbs().rowwise().sum().maxCoeff(&row);
    REQUIRE(w.row(row).cwiseAbs().sum() > 1.1f);
    float observation[5];
    for (int i = 0; i < 5; ++i) observation[i] = w(row, i) < 0 ? -FLT_MAX : FLT_MAX;
    float logits[4];
    relu_raw_q8_logits(observation, logits);
    for (const float z : logits) CHECK(std::isnan(z));
    const unsigned char mask[4] = {1, 1, 1, 1};
    int action = 42;
    CHECK(relu_raw_q8_act_greedy(observation, mask, &action) == -3);
    const float u = 0.5f;
    CHECK(relu_raw_q8_act_sample(observation, mask, &u, &action) == -3);
    CHECK(action == 42);
    // an ordinary observation acts
    const float small[5] = {0.5f, -0.25f, 1.0f, 0.0f, 2.0f};
    CHECK(relu_raw_q8_act_greedy(small, mask, &action) == 0);
    CHECK(action >= 0);
    CHECK(action < 4);
}

TEST_CASE("export_c: bad prefixes and non-finite weights are refused") {
    maskrl::Rng rng(1);
    maskrl::ActorCritic policy(4, maskrl::ActionSpace::multi_discrete({2, 3}),
                               {{8}, {8}, maskrl::Activation::relu});
    policy.init(rng);
    CHECK_THROWS_WITH_AS(maskrl::export_c(policy, {.prefix = "9lives"}),
                         doctest::Contains("not a C identifier"), std::invalid_argument);
    CHECK_THROWS_AS(maskrl::export_c(policy, {.prefix = "a-b"}), std::invalid_argument);
    const maskrl::ExportedC ok = maskrl::export_c(policy, {.prefix = "md"});
    CHECK(ok.header.find("#define md_COMPONENTS 2") != std::string::npos);
    CHECK(ok.macs == 4 * 8 + 8 * 5);
    CHECK(ok.parameters == policy.actor().parameters().size());
    policy.actor().parameters()(3) = std::nanf("");
    CHECK_THROWS_WITH_AS(maskrl::export_c(policy), doctest::Contains("non-finite"),
                         std::invalid_argument);
}

TEST_CASE("export c: a GRU policy keeps its memory in C (the cue corridor)") {
    // cue_gru.{h,c}: a recurrent policy trained on the cue corridor by maskrl-export-cue, whose
    // fork can be taken right only by remembering the cue of the first step. Over 1 000 episodes
    // the C policy (float32 and int8), reset at each episode's start, must choose as the library
    // with its state carried, at every step, and solve the task.
    const maskrl::RecurrentActorCritic policy = maskrl::load_recurrent_policy(
        maskrl::read_checkpoint_file(MASKRL_CUE_POLICY), "cue_gru.mrl");
    REQUIRE(cue_gru_STATE_SIZE == policy.actor().state_size());
    maskrl::envs::CueCorridor env(8);
    std::array<float, 4> obs{};
    maskrl::Matrix column(4, 1), state(policy.actor().state_size(), 1);
    maskrl::RecurrentWorkspace ws;
    const std::uint8_t no_start = 0;
    long long steps = 0, float_same = 0, int8_same = 0;
    int solved_float = 0, solved_int8 = 0;
    double largest = 0;
    float logits[cue_gru_MASK_SIZE];
    for (int episode = 0; episode < 1000; ++episode) {
        env.reset(900000 + static_cast<std::uint64_t>(episode), obs);
        state.setZero();
        cue_gru_reset();
        cue_gru_q8_reset();
        bool right_float = false, right_int8 = false;
        for (bool done = false; !done;) {
            for (int k = 0; k < 4; ++k) column(k, 0) = obs[static_cast<std::size_t>(k)];
            const maskrl::Matrix lib = policy.actor().forward(column, {&no_start, 1}, state, ws);
            state = policy.actor().states(ws);
            const auto m = env.action_mask();
            unsigned char mask[3];
            int library = -1;
            for (int a = 0; a < 3; ++a) {
                mask[a] = m.allowed(a);
                if (mask[a] && (library < 0 || lib(a, 0) > lib(library, 0))) library = a;
            }
            int c_float = -1, c_int8 = -1;
            REQUIRE(cue_gru_act_greedy(obs.data(), mask, &c_float) == 0);
            REQUIRE(cue_gru_q8_act_greedy(obs.data(), mask, &c_int8) == 0);
            float_same += c_float == library;
            int8_same += c_int8 == library;
            ++steps;
            const bool fork = m.allowed(maskrl::envs::CueCorridor::left);
            if (fork) {
                right_float = c_float == env.cue();
                right_int8 = c_int8 == env.cue();
            }
            done = env.step(library, obs).terminated;
        }
        solved_float += right_float;
        solved_int8 += right_int8;
    }
    // the logits themselves, on one more episode (a fresh state in both)
    env.reset(5, obs);
    state.setZero();
    cue_gru_reset();
    for (int t = 0; t < 9; ++t) {
        for (int k = 0; k < 4; ++k) column(k, 0) = obs[static_cast<std::size_t>(k)];
        const maskrl::Matrix lib = policy.actor().forward(column, {&no_start, 1}, state, ws);
        state = policy.actor().states(ws);
        cue_gru_logits(obs.data(), logits);
        for (int a = 0; a < 3; ++a)
            largest = std::max(largest, std::abs(static_cast<double>(logits[a]) - lib(a, 0)));
        env.step(maskrl::envs::CueCorridor::forward, obs);
    }
    MESSAGE("cue corridor in C: ", steps, " steps, argmax equal float32 ", float_same, ", int8 ",
            int8_same, "; solved float32 ", solved_float, ", int8 ", solved_int8,
            " of 1000; largest logit difference ", largest);
    CHECK(float_same == steps);
    CHECK(int8_same >= 0.99 * static_cast<double>(steps));
    CHECK(solved_float >= 950);
    CHECK(solved_int8 >= 950);
    CHECK(largest < 1e-4);
}

namespace {

/// One exported policy's entry points.
struct CPolicy {
    void (*logits)(const float*, float*);
    int (*act_greedy)(const float*, const unsigned char*, int*);
};

/// How the C policy's logits and greedy choices compare with the library's on `states`.
struct GridComparison {
    long long components = 0, same = 0;
    double largest = 0, logit_scale = 0;
};

GridComparison compare_grid(const grid_export::GridPolicy& g, const grid_export::States& states,
                            CPolicy c) {
    GridComparison r;
    const int n_obs = g.policy.actor().input_size();
    const auto mask_size = static_cast<std::size_t>(g.policy.action_space().size());
    const std::size_t components = g.policy.action_space().nvec.size();
    maskrl::Matrix raw(n_obs, 1), normalized(n_obs, 1);
    maskrl::MlpWorkspace ws;
    std::vector<float> c_logits(mask_size);
    std::vector<int> library(components), exported(components);
    const auto mask = std::make_unique<bool[]>(mask_size);
    for (std::size_t t = 0; t < states.observations.size(); ++t) {
        const std::vector<float>& obs = states.observations[t];
        for (int i = 0; i < n_obs; ++i) raw(i, 0) = obs[static_cast<std::size_t>(i)];
        g.normalizer.normalize(raw, normalized);
        const maskrl::Matrix& lib = g.policy.actor().forward(normalized, ws);
        c.logits(obs.data(), c_logits.data());
        for (std::size_t a = 0; a < mask_size; ++a) {
            const auto ai = static_cast<Eigen::Index>(a);
            r.largest = std::max(r.largest, std::abs(static_cast<double>(c_logits[a]) - lib(ai, 0)));
            r.logit_scale = std::max(r.logit_scale, std::abs(static_cast<double>(lib(ai, 0))));
            mask[a] = states.masks[t][a] != 0;
        }
        g.policy.act_greedy({normalized.data(), static_cast<std::size_t>(n_obs)},
                            {mask.get(), mask_size}, library);
        REQUIRE(c.act_greedy(obs.data(), states.masks[t].data(), exported.data()) == 0);
        for (std::size_t k = 0; k < components; ++k) {
            ++r.components;
            r.same += library[k] == exported[k];
        }
    }
    return r;
}

}  // namespace

TEST_CASE("export c: conv policies (grids, pools, normalised observations) act as the library's") {
    // grid10 and grid24 (grid_policies.hpp; exported by maskrl-export-grid at build time): the
    // harvest study's networks with random weights, after observation statistics from random
    // play, on states of random-play episodes with other seeds. float32: the same logits up to
    // rounding (the normalisation in float instead of double, sums of up to 1 152 products in
    // another order: measured 2e-5 to 5e-5 on logits of 0.5 to 1.6, bounded here at 5e-4 of
    // the logits' range) and every greedy choice the same. int8: each layer's input rounded to
    // 8 bits moves the logits by about a hundredth of their range (measured 0.009 and 0.045),
    // so a choice between two nearly equal logits may flip (measured 99.7 and 100 % equal);
    // at least 95 % of the choices must agree.
    struct Case {
        int map, episodes;
        CPolicy float32, int8;
    };
    for (const Case& k : {Case{10, 3, {grid10_logits, grid10_act_greedy},
                               {grid10_q8_logits, grid10_q8_act_greedy}},
                          Case{24, 1, {grid24_logits, grid24_act_greedy},
                               {grid24_q8_logits, grid24_q8_act_greedy}}}) {
        CAPTURE(k.map);
        const grid_export::GridPolicy g = grid_export::make(k.map);
        const grid_export::States states =
            grid_export::random_play(k.map, k.episodes, 99 + static_cast<std::uint64_t>(k.map));
        const GridComparison f = compare_grid(g, states, k.float32);
        const GridComparison q = compare_grid(g, states, k.int8);
        MESSAGE(k.map, "x", k.map, " conv policy in C over ", states.observations.size(),
                " states: float32 largest logit difference ", f.largest, " (logits up to ",
                f.logit_scale, "), greedy choices equal ", f.same, " of ", f.components,
                "; int8 largest difference ", q.largest, ", choices equal ", q.same);
        CHECK(f.same == f.components);
        CHECK(f.largest < 5e-4 * std::max(1.0, f.logit_scale));
        CHECK(static_cast<double>(q.same) >= 0.95 * static_cast<double>(q.components));
        CHECK(q.largest < 0.1 * f.logit_scale);
    }
}

TEST_CASE("export c: a conv policy's files say what they hold and cost") {
    const grid_export::GridPolicy g = grid_export::make(24);
    const maskrl::ExportedC c =
        maskrl::export_c(g.policy, {.prefix = "g", .observation_normalizer = &g.normalizer});
    // conv16k3 on 27 x 24 x 24, conv32k2 on 16 x 11 x 11, dense 800 -> 128 -> the heads
    const long long heads = g.policy.action_space().size();
    CHECK(c.macs == 16LL * 22 * 22 * 27 * 9 + 32LL * 10 * 10 * 16 * 4 + 800LL * 128 + 128 * heads);
    CHECK(c.parameters == g.policy.actor().parameters().size());
    CHECK(c.header.find("27 x 24 x 24 -> conv16k3 -> maxpool2 -> conv32k2 -> maxpool2") !=
          std::string::npos);
    CHECK(c.header.find("normalised first") != std::string::npos);
    CHECK(c.source.find("g_maxpool2(") != std::string::npos);
    // weights (4 bytes each, the biases included) and the statistics (8 bytes per input)
    CHECK(c.weight_bytes == 4 * c.parameters + 8LL * 27 * 24 * 24);
    // statistics whose mean is out of float's range (a crafted file) are refused, by value
    std::string bytes = g.normalizer.encode();
    const double huge = 1e300;
    std::memcpy(bytes.data() + 8 * (3 + 5), &huge, 8);  // the mean of value 5
    const maskrl::ObservationNormalizer out_of_range =
        maskrl::ObservationNormalizer::decode(bytes, g.normalizer.size(), "crafted");
    CHECK_THROWS_WITH_AS(maskrl::export_c(g.policy, {.observation_normalizer = &out_of_range}),
                         doctest::Contains("statistics of value 5 (mean 1000000"),
                         std::invalid_argument);
    // statistics of another size are refused
    const maskrl::ObservationNormalizer wrong(10, 10.0f);
    CHECK_THROWS_WITH_AS(maskrl::export_c(g.policy, {.observation_normalizer = &wrong}),
                         doctest::Contains("statistics are of 10-value observations, the actor "
                                           "reads 15552"),
                         std::invalid_argument);
}

TEST_CASE("export c: a pool of an odd grid last, one dense layer, a GRU: normalised in C") {
    // odd_pool, single_layer and gru_normalized (grid_policies.hpp), exported with observation
    // statistics clipped at 3, on observations spread four times as widely as the statistics'
    // draws (so the clip is reached): the C logits against the library's forward pass on the
    // normalised observation, float32 to rounding (each logit a sum of at most 147 products),
    // int8 to a tenth of the logits' range; the GRU's state carried in both over 40 steps.
    const auto largest_difference = [](const float* c, const maskrl::Matrix& lib, double& scale) {
        double largest = 0;
        for (Eigen::Index a = 0; a < lib.rows(); ++a) {
            largest = std::max(largest, std::abs(static_cast<double>(c[a]) - lib(a, 0)));
            scale = std::max(scale, std::abs(static_cast<double>(lib(a, 0))));
        }
        return largest;
    };
    maskrl::MlpWorkspace ws;
    maskrl::Matrix raw, normalized;
    const auto normalize = [&](const maskrl::ObservationNormalizer& n, const std::vector<float>& obs) {
        raw.resize(static_cast<Eigen::Index>(obs.size()), 1);
        for (std::size_t i = 0; i < obs.size(); ++i) raw(static_cast<Eigen::Index>(i), 0) = obs[i];
        n.normalize(raw, normalized);
        return (normalized.array().abs() == n.clip()).count();  // values at the clip
    };
    // a feed-forward policy's C logits (float32, then optionally int8) on `count` observations:
    // the largest difference of each, the logits' range and the values normalised to the clip
    struct Differences {
        double float32 = 0, int8 = 0, scale = 0;
        long long clipped = 0;
    };
    using Logits = void (*)(const float*, float*);
    const auto compare = [&](const grid_export::GridPolicy& g, int count, std::uint64_t seed,
                             Logits float32, Logits int8) {
        Differences d;
        std::vector<float> logits(static_cast<std::size_t>(g.policy.action_space().size()));
        for (const auto& obs :
             grid_export::random_observations(g.policy.actor().input_size(), count, seed)) {
            d.clipped += normalize(g.normalizer, obs);
            const maskrl::Matrix& lib = g.policy.actor().forward(normalized, ws);
            float32(obs.data(), logits.data());
            d.float32 = std::max(d.float32, largest_difference(logits.data(), lib, d.scale));
            if (!int8) continue;
            int8(obs.data(), logits.data());
            d.int8 = std::max(d.int8, largest_difference(logits.data(), lib, d.scale));
        }
        return d;
    };
    {
        const grid_export::GridPolicy g = grid_export::make_odd_pool();
        const Differences d = compare(g, 300, 61, odd_pool_logits, odd_pool_q8_logits);
        MESSAGE("odd pool (", g.policy.actor().trunk().describe(), "): largest logit difference "
                "float32 ", d.float32, ", int8 ", d.int8, " (logits up to ", d.scale, "); ",
                d.clipped, " normalised values at the clip");
        CHECK(d.clipped > 0);
        CHECK(d.float32 < 1e-5 * std::max(1.0, d.scale));
        CHECK(d.int8 < 0.1 * d.scale);
    }
    {
        const grid_export::GridPolicy g = grid_export::make_single_layer();
        REQUIRE(g.policy.actor().layer_count() == 1);
        const Differences d = compare(g, 300, 62, single_layer_logits, nullptr);
        MESSAGE("single dense layer: largest logit difference ", d.float32, " (logits up to ",
                d.scale, "); ", d.clipped, " normalised values at the clip");
        CHECK(d.clipped > 0);
        CHECK(d.float32 < 1e-5 * std::max(1.0, d.scale));
    }
    {
        const grid_export::RecurrentPolicy r = grid_export::make_recurrent();
        const auto observations = grid_export::random_observations(6, 40, 63);
        maskrl::RecurrentWorkspace rws;
        maskrl::Matrix state = maskrl::Matrix::Zero(r.policy.actor().state_size(), 1);
        const std::uint8_t no_start = 0;
        double f = 0, scale = 0;
        float logits[gru_normalized_MASK_SIZE];
        gru_normalized_reset();
        for (const auto& obs : observations) {
            normalize(r.normalizer, obs);
            const maskrl::Matrix lib = r.policy.actor().forward(normalized, {&no_start, 1}, state, rws);
            state = r.policy.actor().states(rws);
            gru_normalized_logits(obs.data(), logits);
            f = std::max(f, largest_difference(logits, lib, scale));
        }
        MESSAGE("GRU with normalised observations, 40 steps: largest logit difference ", f,
                " (logits up to ", scale, ")");
        CHECK(f < 1e-5 * std::max(1.0, scale));
    }
}
