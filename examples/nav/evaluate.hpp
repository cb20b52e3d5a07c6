#pragma once
// `maskrl-nav eval`: the 600-map evaluation protocol, stepped as one batch.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <maskrl/envs/nav/map.hpp>
#include <maskrl/envs/nav/masks.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/mask.hpp>
#include <maskrl/matrix.hpp>
#include <maskrl/policy.hpp>

#include "nav_policy.hpp"
#include "physics_choice.hpp"
#include <maskrl/random.hpp>
#include <maskrl/thread_team.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace nav_example {

using maskrl::envs::nav::MaskKind;
using nlohmann::json;

/// How the evaluated robot is handicapped (the paper's Table 2).
struct Denial {
    bool all_sonars = false;   ///< no distance sensors
    bool random_half = false;  ///< a random half (6 of 13... see docs) each episode
    std::vector<int> sonars;   ///< these sonars denied
    bool touch = false;        ///< touch sensors read 0
};

/// What to evaluate.
struct NavEvaluateOptions {
    std::uint64_t seed = 0;
    int episodes_per_set = 100;
    MaskKind mask = MaskKind::advanced;
    Denial denial;
    bool deterministic = false;
    int threads = 2;
    double progress_seconds = 5;
    int max_concurrent = 4096;  ///< episodes stepped together at most (a block of the plan)
    int decision_steps = 1;     ///< simulator steps per decision, as the agent was trained
    bool stall_escape = false;  ///< the stall escape on top of the mask (NavConfig)
    PhysicsModel physics = PhysicsModel::kinematic;  ///< the robot model (NavConfig::physics)
    /// The kinematic model's contact (NavConfig::contact), as the agent was trained.
    maskrl::envs::nav::ContactModel contact = maskrl::envs::nav::ContactModel::axes;
    /// The critic's value is averaged over the states (before each step) that lie closer than
    /// this to the target (m; 0 = not computed): NavEvaluationResult::value_near_target().
    double value_radius = 0;
};

/// Where an episode left the robot: what tells the ways of failing apart.
struct EpisodeEnd {
    double final_distance = 0;  ///< distance to the target at the end (m)
    bool in_contact = false;    ///< a touch sensor read 1 on the last step
    /// How far the robot moved over the episode's last 1 024 to 2 048 steps (m; over the whole
    /// episode when it was shorter).
    double recent_travel = 0;
    bool wheels_turning = false;  ///< a wheel speed was not 0 on the last step
    bool blocked = false;         ///< an obstacle or wall stopped the last step's motion
};

/// Steps between the position marks that recent_travel is measured from.
inline constexpr long long travel_window = 1024;

/// "Near the target" for a parked robot, and the periodic evaluation's value radius (m).
inline constexpr double near_target_m = 1.0;

/// Why an episode failed, from how it ended (every evaluation failure is a timeout: the
/// evaluation has no collision limit).
enum class FailureCause {
    none,
    pressed_on_obstacle,
    wedged,
    parked_near_target,
    parked_elsewhere,
    moving
};

inline std::string_view to_string(FailureCause c) {
    switch (c) {
        case FailureCause::none: return "none";
        case FailureCause::pressed_on_obstacle: return "pressed on an obstacle";
        case FailureCause::wedged: return "wedged without touch";
        case FailureCause::parked_near_target: return "parked near the target";
        case FailureCause::parked_elsewhere: return "parked elsewhere";
        case FailureCause::moving: return "still moving";
    }
    return "?";
}

/// The cause of a failed episode: a touch sensor pressed at the end; else stationary (under
/// 5 cm over the last window) with the wheels turning against something the bumper does not
/// feel (a thin leg, a side or the back); else stationary within 1 m of the target, or
/// farther; else still moving.
inline FailureCause failure_cause(const maskrl::envs::nav::EpisodeInfo& e, const EpisodeEnd& end) {
    if (e.outcome == maskrl::envs::nav::EpisodeOutcome::reached_target) return FailureCause::none;
    if (end.in_contact) return FailureCause::pressed_on_obstacle;
    if (end.recent_travel < 0.05 && end.wheels_turning && end.blocked) return FailureCause::wedged;
    if (end.recent_travel < 0.05)
        return end.final_distance < near_target_m ? FailureCause::parked_near_target
                                        : FailureCause::parked_elsewhere;
    return FailureCause::moving;
}

/// The episodes of an evaluation, each as the environment accounts for it (EpisodeInfo:
/// outcome, steps, reward, steps in contact) and where it left the robot, in plan order: map
/// k of set s is `episodes[s * episodes_per_set + k]`.
struct NavEvaluationResult {
    int episodes_per_set = 100;                            ///< maps per set
    std::vector<maskrl::envs::nav::EpisodeInfo> episodes;  ///< every episode, in plan order
    std::vector<EpisodeEnd> ends;                          ///< how each ended, in plan order
    double value_near_sum = 0;          ///< the critic's values summed over the near states
    long long value_near_states = 0;    ///< states within NavEvaluateOptions::value_radius

    /// The critic's mean value over the states near the target (NaN where none was, or the
    /// value was not asked for).
    double value_near_target() const {
        return value_near_states > 0 ? value_near_sum / static_cast<double>(value_near_states)
                                     : std::numeric_limits<double>::quiet_NaN();
    }

    /// The set episode i belongs to, and its map within the set.
    int set_of(std::size_t i) const { return static_cast<int>(i) / episodes_per_set; }
    int map_of(std::size_t i) const { return static_cast<int>(i) % episodes_per_set; }
};

/// The evaluation maps, K per set, drawn in set order from one generator seeded with the
/// evaluation seed (with K = 100 exactly maskrl::envs::nav::evaluation_maps(seed)), and one
/// generator per episode from the seed alone. Episodes are dealt out in plan order, a block at
/// a time, so that no evaluation has to hold all of its maps at once.
class EvaluationPlan {
  public:
    EvaluationPlan(std::uint64_t seed, int per_set)
        : per_set_(per_set), maps_(seed), episodes_(seed ^ 0x5eed5eed5eedULL) {}

    /// Episodes in all (6 sets).
    int size() const {
        return static_cast<int>(maskrl::envs::nav::evaluation_sets.size()) * per_set_;
    }
    /// The next episode's map and generator (episode next_index()).
    std::pair<maskrl::envs::nav::Map, maskrl::Rng> next() {
        const auto set = static_cast<std::size_t>(next_ / per_set_);
        ++next_;
        auto map = maskrl::envs::nav::make_map(maskrl::envs::nav::evaluation_sets[set].difficulty,
                                               maps_);
        return {std::move(map), maskrl::Rng(episodes_.split())};
    }
    int next_index() const { return next_; }

  private:
    int per_set_, next_ = 0;
    maskrl::Rng maps_, episodes_;
};

/// The whole plan at once: episode i's set and map (tests, small evaluations).
inline std::vector<std::pair<int, maskrl::envs::nav::Map>> evaluation_plan(std::uint64_t seed,
                                                                           int k) {
    EvaluationPlan plan(seed, k);
    std::vector<std::pair<int, maskrl::envs::nav::Map>> out;
    while (plan.next_index() < plan.size()) {
        const int set = plan.next_index() / k;
        out.emplace_back(set, plan.next().first);
    }
    return out;
}

/// The evaluation environment configuration for `o`.
inline maskrl::envs::nav::NavConfig evaluation_config(const NavEvaluateOptions& o) {
    maskrl::envs::nav::NavConfig c = maskrl::envs::nav::NavConfig::evaluation();
    c.mask = o.mask;
    c.deny_touch = o.denial.touch;
    c.decision_steps = o.decision_steps;
    c.stall_escape = o.stall_escape;
    c.physics = physics_factory(o.physics);
    c.contact = o.contact;
    if (o.denial.all_sonars)
        for (int i = 0; i < maskrl::envs::nav::sonar_count; ++i) c.denied_sonars.push_back(i);
    else
        c.denied_sonars = o.denial.sonars;
    if (o.denial.random_half) c.random_denied_sonars = maskrl::envs::nav::random_half_of_sonars;
    return c;
}

/// Picks an action uniformly among the allowed ones.
inline int uniform_allowed(maskrl::Mask<maskrl::envs::nav::action_count> mask, maskrl::Rng& rng) {
    int pick = static_cast<int>(rng.below(static_cast<std::uint64_t>(mask.count())));
    for (int a = 0; a < maskrl::envs::nav::action_count; ++a)
        if (mask.allowed(a) && pick-- == 0) return a;
    return maskrl::envs::nav::no_action;
}

/// Runs episode `index` of the plan alone (as evaluate() runs it, one sample at a time) and
/// returns the robot's path; `env` is left at the episode's end.
inline std::vector<maskrl::envs::nav::Vec2> run_single_episode(
    const std::optional<NavPolicy>& policy, const NavEvaluateOptions& o, int index,
    maskrl::envs::nav::NavEnv& env) {
    using maskrl::envs::nav::NavEnv;
    EvaluationPlan plan(o.seed, o.episodes_per_set);
    if (index < 0 || index >= plan.size())
        throw std::out_of_range("episode " + std::to_string(index) + " of a plan of " +
                                std::to_string(plan.size()));
    while (plan.next_index() < index) (void)plan.next();
    auto [map, episode_rng] = plan.next();
    maskrl::Rng* const rng = &episode_rng;
    env = NavEnv(evaluation_config(o));
    maskrl::Matrix obs(NavEnv::observation_size, 1);
    maskrl::MaskMatrix mask(NavEnv::action_count, 1);
    std::span<float> obs_span{obs.data(), static_cast<std::size_t>(NavEnv::observation_size)};
    env.reset(map, rng->split(), obs_span);
    NavPolicy::Workspace ws;
    NavPolicy::Memory memory = policy ? policy->memory(1) : NavPolicy::Memory{};
    const int slot = 0;
    std::vector<maskrl::envs::nav::Vec2> path{env.pose().position};
    while (!env.episode().done()) {
        const auto m = env.action_mask();
        int action = 0;
        if (policy) {
            for (int a = 0; a < NavEnv::action_count; ++a) mask(a, 0) = m.allowed(a);
            policy->act(obs, mask, {&rng, 1}, o.deterministic, {&action, 1}, {&slot, 1}, memory,
                        ws);
        } else {
            action = uniform_allowed(m, *rng);
        }
        env.step(action, obs_span);
        path.push_back(env.pose().position);
    }
    return path;
}

/// Runs every episode of the plan; `policy` empty means uniform over allowed actions. The
/// episodes of a block (at most o.max_concurrent; the 600-map protocol is one) advance in lockstep so the networks
/// see one batch per step; each episode has its own generator, so its actions do not depend on
/// the others, and `o.threads` step the environments without changing a result.
inline NavEvaluationResult evaluate(const std::optional<NavPolicy>& policy,
                                    const NavEvaluateOptions& o) {
    using maskrl::envs::nav::NavEnv;
    EvaluationPlan plan(o.seed, o.episodes_per_set);
    const int total = plan.size();
    NavEvaluationResult result{o.episodes_per_set, {}};
    result.episodes.reserve(static_cast<std::size_t>(total));
    result.ends.reserve(static_cast<std::size_t>(total));
    if (o.max_concurrent < 1)
        throw std::invalid_argument("NavEvaluateOptions.max_concurrent = " +
                                    std::to_string(o.max_concurrent) + ", expected >= 1");
    const int block = std::min(total, o.max_concurrent);
    std::vector<NavEnv> envs(static_cast<std::size_t>(block), NavEnv(evaluation_config(o)));
    std::vector<maskrl::Rng> rngs;
    maskrl::Matrix all_obs(NavEnv::observation_size, block);
    const auto obs_of = [&](int i) {
        return std::span<float>{all_obs.col(i).data(),
                                static_cast<std::size_t>(NavEnv::observation_size)};
    };
    std::vector<int> active, actions(static_cast<std::size_t>(block));
    // two position marks per episode, at least travel_window steps apart once it is that long
    std::vector<maskrl::envs::nav::Vec2> mark(static_cast<std::size_t>(block)),
        previous_mark(static_cast<std::size_t>(block));
    std::vector<long long> mark_step(static_cast<std::size_t>(block));
    std::vector<maskrl::Rng*> active_rngs;
    maskrl::Matrix obs;
    maskrl::MaskMatrix masks;
    NavPolicy::Workspace ws, critic_ws;
    // each episode of the block keeps its memory in the slot of its index in the block
    NavPolicy::Memory memory;
    maskrl::Matrix near_obs;  // the states near the target, for the critic
    std::vector<int> near, near_slots;
    maskrl::ThreadTeam team(o.threads);
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    long long steps = 0;
    while (plan.next_index() < total) {
        const int n = std::min(block, total - plan.next_index());
        rngs.clear();
        for (int i = 0; i < n; ++i) {
            auto [map, rng] = plan.next();
            rngs.push_back(rng);
            envs[static_cast<std::size_t>(i)] = NavEnv(evaluation_config(o));
            envs[static_cast<std::size_t>(i)].reset(map, rngs.back().split(), obs_of(i));
            mark[static_cast<std::size_t>(i)] = previous_mark[static_cast<std::size_t>(i)] =
                envs[static_cast<std::size_t>(i)].pose().position;
            mark_step[static_cast<std::size_t>(i)] = 0;
        }
        active.resize(static_cast<std::size_t>(n));
        for (int i = 0; i < n; ++i) active[static_cast<std::size_t>(i)] = i;
        if (policy) memory = policy->memory(n);
        while (!active.empty()) {
            const int m = static_cast<int>(active.size());
            obs.resize(NavEnv::observation_size, m);
            masks.resize(NavEnv::action_count, m);
            active_rngs.resize(static_cast<std::size_t>(m));
            for (int b = 0; b < m; ++b) {
                obs.col(b) = all_obs.col(active[b]);
                const auto mask = envs[active[b]].action_mask();
                for (int a = 0; a < NavEnv::action_count; ++a) masks(a, b) = mask.allowed(a);
                active_rngs[static_cast<std::size_t>(b)] = &rngs[active[b]];
            }
            if (policy && policy->has_critic() && o.value_radius > 0) {
                near.clear();
                for (int b = 0; b < m; ++b)
                    if (envs[active[b]].distance_to_target() < o.value_radius) near.push_back(b);
                if (policy->critic_needs_every_step()) {
                    // a critic with memory sees every step; the near ones are summed
                    const auto& v = policy->values(obs, active, memory, critic_ws);
                    for (int b : near) result.value_near_sum += v(0, b);
                    result.value_near_states += static_cast<long long>(near.size());
                } else if (!near.empty()) {
                    near_obs.resize(NavEnv::observation_size, static_cast<int>(near.size()));
                    near_slots.clear();
                    for (std::size_t j = 0; j < near.size(); ++j) {
                        near_obs.col(static_cast<int>(j)) = obs.col(near[j]);
                        near_slots.push_back(active[near[j]]);
                    }
                    const auto& v = policy->values(near_obs, near_slots, memory, critic_ws);
                    for (int j = 0; j < v.cols(); ++j) result.value_near_sum += v(0, j);
                    result.value_near_states += v.cols();
                }
            }
            if (policy) {
                policy->act(obs, masks, active_rngs, o.deterministic,
                            std::span<int>(actions.data(), static_cast<std::size_t>(m)), active,
                            memory, ws);
            } else {
                for (int b = 0; b < m; ++b)
                    actions[b] = uniform_allowed(envs[active[b]].action_mask(), rngs[active[b]]);
            }
            team.parallel_for(m, [&](int b) {
                const auto i = static_cast<std::size_t>(active[b]);
                NavEnv& env = envs[i];
                env.step(actions[b], obs_of(active[b]));
                if (env.episode().steps - mark_step[i] >= travel_window) {
                    previous_mark[i] = mark[i];
                    mark[i] = env.pose().position;
                    mark_step[i] = env.episode().steps;
                }
            });
            steps += m;
            std::erase_if(active, [&](int i) { return envs[i].episode().done(); });
            const auto now = std::chrono::steady_clock::now();
            if (o.progress_seconds > 0 &&
                std::chrono::duration<double>(now - last_print).count() >= o.progress_seconds) {
                last_print = now;
                const double t = std::chrono::duration<double>(now - start).count();
                const int done = plan.next_index() - static_cast<int>(active.size());
                std::fprintf(stderr,
                             "eval: %d/%d episodes done, %d running | %lld steps | %.0f steps/s\n",
                             done, total, static_cast<int>(active.size()), steps, steps / t);
            }
        }
        for (int i = 0; i < n; ++i) {
            const NavEnv& env = envs[static_cast<std::size_t>(i)];
            result.episodes.push_back(env.episode());
            const auto touch = env.touch();
            const auto wheels = env.wheel_speeds();
            result.ends.push_back(
                {env.distance_to_target(), touch.left || touch.right,
                 length(env.pose().position - previous_mark[static_cast<std::size_t>(i)]),
                 wheels.left != 0.0 || wheels.right != 0.0, env.last_move().blocked});
        }
    }
    return result;
}

/// The summary object of eval.json for a group of episodes.
inline json summarise(const std::vector<const maskrl::envs::nav::EpisodeInfo*>& group) {
    const double n = static_cast<double>(group.size());
    double ok = 0, r = 0, r2 = 0, l = 0, l2 = 0, c = 0;
    for (const auto* e : group) {
        ok += e->outcome == maskrl::envs::nav::EpisodeOutcome::reached_target;
        r += e->total_reward;
        r2 += e->total_reward * e->total_reward;
        l += e->steps;
        l2 += static_cast<double>(e->steps) * e->steps;
        c += e->collision_steps;
    }
    const auto stdev = [n](double s, double s2) {
        return std::sqrt(std::max(0.0, s2 / n - (s / n) * (s / n)));
    };
    return {{"episodes", group.size()},     {"success_rate", ok / n}, {"reward_mean", r / n},
            {"reward_std", stdev(r, r2)},   {"length_mean", l / n},   {"length_std", stdev(l, l2)},
            {"collision_steps_mean", c / n}};
}

/// eval.json: overall and per-set summaries.
inline json eval_report(const NavEvaluationResult& results) {
    std::vector<const maskrl::envs::nav::EpisodeInfo*> all;
    json sets = json::array();
    for (std::size_t s = 0; s < maskrl::envs::nav::evaluation_sets.size(); ++s) {
        std::vector<const maskrl::envs::nav::EpisodeInfo*> group;
        for (std::size_t i = 0; i < results.episodes.size(); ++i)
            if (results.set_of(i) == static_cast<int>(s)) group.push_back(&results.episodes[i]);
        const auto& d = maskrl::envs::nav::evaluation_sets[s].difficulty;
        json j = summarise(group);
        j["name"] = "set " + std::to_string(s) + ": " +
                    std::string(maskrl::envs::nav::to_string(d.kind)) + ", " +
                    std::to_string(d.obstacles) + " obstacles, target " +
                    std::to_string(d.target_min) + ".." + std::to_string(d.target_max);
        sets.push_back(j);
    }
    for (const auto& e : results.episodes) all.push_back(&e);
    int count[6] = {};  // by FailureCause
    for (std::size_t i = 0; i < results.episodes.size() && i < results.ends.size(); ++i)
        ++count[static_cast<int>(failure_cause(results.episodes[i], results.ends[i]))];
    json failures = json::object();
    for (FailureCause c : {FailureCause::pressed_on_obstacle, FailureCause::wedged,
                           FailureCause::parked_near_target,
                           FailureCause::parked_elsewhere, FailureCause::moving})
        failures[std::string(to_string(c))] = count[static_cast<int>(c)];
    return {{"overall", summarise(all)}, {"sets", sets}, {"failures", failures}};
}

/// One CSV row per episode.
inline std::string episodes_csv(const NavEvaluationResult& results) {
    std::string out =
        "set,index,outcome,success,steps,reward,collision_steps,final_distance,final_contact,"
        "recent_travel,wheels_turning,blocked,failure\n";
    char row[320];
    for (std::size_t i = 0; i < results.episodes.size(); ++i) {
        const auto& e = results.episodes[i];
        const EpisodeEnd end = i < results.ends.size() ? results.ends[i] : EpisodeEnd{};
        std::snprintf(row, sizeof row, "%d,%d,%s,%d,%lld,%.6f,%lld,%.4f,%d,%.4f,%d,%d,%s\n",
                      results.set_of(i), results.map_of(i),
                      std::string(maskrl::envs::nav::to_string(e.outcome)).c_str(),
                      e.outcome == maskrl::envs::nav::EpisodeOutcome::reached_target ? 1 : 0,
                      e.steps, e.total_reward, e.collision_steps, end.final_distance,
                      end.in_contact ? 1 : 0, end.recent_travel, end.wheels_turning ? 1 : 0,
                      end.blocked ? 1 : 0,
                      std::string(to_string(failure_cause(e, end))).c_str());
        out += row;
    }
    return out;
}

/// The printed results table.
inline std::string eval_table(const json& report) {
    std::string out;
    char line[256];
    std::snprintf(line, sizeof line, "%-44s %8s %9s %14s %14s %10s\n", "set", "episodes", "success",
                  "reward", "length", "collisions");
    out += line;
    auto row = [&](const json& j, const std::string& name) {
        std::snprintf(line, sizeof line, "%-44s %8d %8.1f%% %7.1f ±%5.0f %7.0f ±%5.0f %10.1f\n",
                      name.c_str(), j["episodes"].get<int>(), 100 * j["success_rate"].get<double>(),
                      j["reward_mean"].get<double>(), j["reward_std"].get<double>(),
                      j["length_mean"].get<double>(), j["length_std"].get<double>(),
                      j["collision_steps_mean"].get<double>());
        out += line;
    };
    for (const auto& s : report["sets"]) row(s, s["name"].get<std::string>());
    row(report["overall"], "overall");
    if (report.contains("failures")) {
        out += "failures:";
        for (const auto& [cause, n] : report["failures"].items())
            out += " " + cause + " " + std::to_string(n.get<int>()) + ",";
        out.back() = '\n';
    }
    return out;
}

}  // namespace nav_example
