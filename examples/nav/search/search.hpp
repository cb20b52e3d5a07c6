#pragma once
/// \file
/// The search use case of Tsampazis et al. (section 3.4, Fig. 4): a navigation policy drives
/// as a local planner while an occupancy map built from its sonars supplies exploration
/// targets, until a forward camera recognises a rubber duck; the duck's estimated position then
/// becomes the target. `run_search` runs one search with any callable policy; the target
/// reaches the policy through `NavEnv::set_target`, exactly as a target reaches it in training
/// (distance normalised by the distance when it was given, angle from the heading). The
/// pictures are drawn apart, in draw/search_svg.hpp, from the trace a search leaves.
/// See docs/SEARCH.md for every rule and number.

#include <array>
#include <concepts>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <maskrl/envs/nav/map.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/mask.hpp>
#include <maskrl/random.hpp>

#include "search/camera.hpp"
#include "search/exploration.hpp"
#include "search/occupancy.hpp"

namespace nav_example {

using namespace maskrl::envs::nav;
using maskrl::Mask;
using maskrl::Rng;

/// Step limit of a search: four training episodes (65 536 steps of 32 ms, 35 simulated minutes).
inline constexpr long long search_step_limit = 65'536;

/// Maps of the search: the random generator with all 25 obstacles; the duck goes where that
/// generator puts the target, a free cell at Manhattan distance 5 to 12 from the robot's with an
/// 8-connected cell path to it (the last evaluation set's difficulty).
inline constexpr Difficulty search_difficulty{MapKind::random, 25, 5, 12};

/// Where the exploration targets come from.
enum class TargetSource : std::uint8_t {
    frontier,  ///< the occupancy map's frontier (FrontierExplorer)
    random,    ///< the map-less baseline: uniform over the arena (RandomExplorer)
};

/// Everything a search is run with.
struct SearchConfig {
    long long step_limit = search_step_limit;       ///< the search fails at this many steps
    TargetSource targets = TargetSource::frontier;  ///< exploration targets
    OccupancyConfig occupancy{};                    ///< the map's sensor model
    ExplorationConfig exploration{};                ///< target choice and renewal
    CameraConfig camera{};                          ///< camera and recognition
    double success_distance = 0.1;  ///< the duck is found when the robot origin is this close
    /// Reaching the estimate (this close) without finding the duck drops the estimate.
    double estimate_reached = 0.1;
    /// A fused estimate that moved this far (m) moves the target (kept as the same target).
    double estimate_moved = 0.01;
    bool sonar_noise = true;  ///< the sonars' Gaussian noise
    int path_every = 16;      ///< the trace keeps one pose in this many steps
    /// Simulator steps per decision, as the agent was trained (NavConfig::decision_steps): the
    /// camera and the map update once per decision.
    int decision_steps = 1;
    bool stall_escape = false;  ///< the stall escape on top of the mask (NavConfig)
    /// The kinematic model's contact (NavConfig::contact), as the agent was trained.
    ContactModel contact = ContactModel::axes;
    PhysicsFactory physics{};  ///< the robot model (NavConfig::physics; empty: kinematic)
};

/// One search: the map (its target cell holds the duck) and the duck's position.
struct SearchTask {
    Map map;    ///< obstacles and the robot's start; `map.target()` is the duck
    Vec2 duck;  ///< true position of the duck (m): only the camera model sees it
};

/// The search tasks of a run: `count` maps drawn in order from one generator seeded with `seed`.
inline std::vector<SearchTask> search_tasks(std::uint64_t seed, int count) {
    Rng rng(seed);
    std::vector<SearchTask> tasks;
    for (int i = 0; i < count; ++i) {
        Map map = random_map(search_difficulty, rng);
        const Vec2 duck = map.target();
        tasks.push_back({std::move(map), duck});
    }
    return tasks;
}

/// How a search went.
struct SearchResult {
    bool success = false;            ///< the robot came within `success_distance` of the duck
    long long steps = 0;             ///< steps taken
    double explored_fraction = 0.0;  ///< of the truly free cells, those the map knows at the end
    long long first_detection_step = -1;  ///< step of the first detection; -1 never seen
    long long detections = 0;             ///< steps in which the camera recognised the duck
    int exploration_targets = 0;          ///< exploration targets given
    int dropped_estimates = 0;            ///< estimates reached without finding the duck
    double estimate_error = -1.0;         ///< final estimate to true duck (m); -1 when none
    bool explored_all = false;            ///< the frontier ran out (all reachable space known)
    long long collision_steps = 0;        ///< steps with a touch sensor at 1
};

/// What a search looked like, for pictures.
struct SearchTrace {
    /// An exploration target and the step it was given.
    struct Target {
        long long step = 0;        ///< when
        ExplorationTarget target;  ///< what and why
    };
    /// The first detection: where the robot was and what the camera saw.
    struct FirstDetection {
        long long step = 0;   ///< when
        Pose robot;           ///< the robot's pose then
        Detection detection;  ///< the detection (with its single-frame estimate)
    };
    std::vector<Vec2> path;                         ///< robot positions, one per `path_every` steps
    std::vector<Target> targets;                    ///< exploration targets in order
    std::optional<FirstDetection> first_detection;  ///< the detection moment
    std::optional<Vec2> estimate;                   ///< the fused duck estimate at the end
    Pose final_pose;                                ///< where the robot ended
    OccupancyGrid occupancy;                        ///< the map as the robot built it, at the end
};

/// A policy for the search: an action from the 48-value observation and the allowed actions.
template <class P>
concept SearchPolicy = requires(P& p, std::span<const float> obs, Mask<NavEnv::action_count> m) {
    { p(obs, m) } -> std::convertible_to<int>;
};

namespace detail {

template <class Explorer, SearchPolicy Policy>
SearchResult search_loop(const SearchTask& task, std::uint64_t seed, Policy& policy,
                         const SearchConfig& config, SearchTrace* trace) {
    Rng rng(seed);
    NavConfig nav = NavConfig::evaluation();
    nav.end_at_target = false;
    nav.step_limit = config.step_limit;
    nav.mask = MaskKind::advanced;
    nav.sonar_noise = config.sonar_noise;
    nav.decision_steps = config.decision_steps;
    nav.stall_escape = config.stall_escape;
    nav.contact = config.contact;
    nav.physics = config.physics;
    NavEnv env(nav);
    std::array<float, NavEnv::observation_size> obs{};
    // The map's own target is the duck: the first exploration target replaces it before the
    // policy sees an observation or a mask that depends on it.
    env.reset(task.map, rng.split(), obs);
    Rng camera_rng(rng.split());
    Explorer explorer(config.exploration, rng.split());
    OccupancyGrid grid(config.occupancy);
    grid.update(env.pose(), env.sonar_readings());
    ObjectEstimate duck;
    bool approaching = false;  // the target is the duck's estimate
    Vec2 aimed_at;             // the estimate the target was last set to
    SearchResult result;
    if (trace) trace->path.assign(1, env.pose().position);
    long long traced_at = 0;  // the step of the last pose the trace kept

    for (;;) {
        const long long step = env.episode().steps;
        if (auto det = detect(env.pose(), task.duck, env.world(), config.camera, camera_rng)) {
            duck.add(*det);
            ++result.detections;
            if (result.first_detection_step < 0) {
                result.first_detection_step = step;
                if (trace) trace->first_detection = {{step, env.pose(), *det}};
            }
        }
        if (duck.known()) {
            const Vec2 estimate = duck.position();
            if (!approaching) {
                env.set_target(estimate, obs);
                explorer.clear();
                approaching = true;
                aimed_at = estimate;
            } else if (length(estimate - aimed_at) > config.estimate_moved) {
                env.set_target(estimate, obs, TargetUpdate::refined);
                aimed_at = estimate;
            }
        } else if (auto t = explorer.update(grid, env.pose().position, step)) {
            env.set_target(t->position, obs);
            ++result.exploration_targets;
            if (trace) trace->targets.push_back({step, *t});
        }

        env.step(policy(std::span<const float>(obs), env.action_mask()), obs);
        grid.update(env.pose(), env.sonar_readings());
        if (trace && config.path_every > 0 && env.episode().steps - traced_at >= config.path_every) {
            trace->path.push_back(env.pose().position);
            traced_at = env.episode().steps;
        }

        if (length(env.pose().position - task.duck) < config.success_distance) {
            result.success = true;
            break;
        }
        if (approaching && env.distance_to_target() < config.estimate_reached) {
            duck.clear();
            approaching = false;
            ++result.dropped_estimates;
        }
        if (env.episode().done()) break;  // the step limit
    }
    result.steps = env.episode().steps;
    result.collision_steps = env.episode().collision_steps;
    result.explored_fraction = explored_fraction(grid, env.world());
    if constexpr (std::same_as<Explorer, FrontierExplorer>)
        result.explored_all = explorer.exhausted();
    if (duck.known()) result.estimate_error = length(duck.position() - task.duck);
    if (trace) {
        trace->path.push_back(env.pose().position);
        if (duck.known()) trace->estimate = duck.position();
        trace->final_pose = env.pose();
        trace->occupancy = grid;
    }
    return result;
}

}  // namespace detail

/// Runs one search of `task` with `policy` (sampled or not: the policy's business) and the
/// advanced mask. `seed` drives the sonar noise, the camera noise and the exploration's own
/// draws; the same seed and policy give the same search. `trace`, when not null, receives
/// what a picture needs.
template <SearchPolicy Policy>
SearchResult run_search(const SearchTask& task, std::uint64_t seed, Policy& policy,
                        const SearchConfig& config = {}, SearchTrace* trace = nullptr) {
    if (config.targets == TargetSource::random)
        return detail::search_loop<RandomExplorer>(task, seed, policy, config, trace);
    return detail::search_loop<FrontierExplorer>(task, seed, policy, config, trace);
}

}  // namespace nav_example
