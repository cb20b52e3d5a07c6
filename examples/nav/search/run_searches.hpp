#pragma once
// `maskrl-nav search`: the trained agent as the local planner of an object search (the paper's
// section 3.4), over K maps, with search.json and pictures of the first few.

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <maskrl/envs/nav/nav_env.hpp>

#include "physics_choice.hpp"
#include <maskrl/matrix.hpp>
#include <maskrl/policy.hpp>
#include <maskrl/random.hpp>
#include <maskrl/thread_team.hpp>

#include "nav_policy.hpp"
#include "search/search.hpp"

namespace nav_example {

using nlohmann::json;

/// What to search.
struct SearchOptions {
    std::uint64_t seed = 0;  ///< fixes the maps and every search's noise
    int maps = 100;          ///< how many maps
    TargetSource targets = TargetSource::frontier;
    bool deterministic = false;   ///< most probable action instead of sampling
    int threads = 2;              ///< searches run side by side
    int pictures = 3;             ///< traces kept (and drawn) for the first this many maps
    double progress_seconds = 5;  ///< seconds between progress lines (0: none)
    int decision_steps = 1;       ///< simulator steps per decision, as the agent was trained
    bool stall_escape = false;    ///< the stall escape on top of the mask
    /// The kinematic model's contact, as the agent was trained.
    maskrl::envs::nav::ContactModel contact = maskrl::envs::nav::ContactModel::axes;
    PhysicsModel physics = PhysicsModel::kinematic;  ///< the robot model, as the agent was trained
};

/// The trained actor as a search policy: one forward pass per step, sampled (as the authors
/// evaluate) or argmax, under the mask. Each search has its own; they share the agent. An
/// agent with memory carries it through the whole search (a new target is not a new episode:
/// the obstacles it has passed are still there).
class ActorPolicy {
  public:
    ActorPolicy(const NavPolicy& agent, std::uint64_t seed, bool deterministic)
        : agent_(&agent),
          rng_(seed),
          deterministic_(deterministic),
          obs_(NavEnv::observation_size, 1),
          mask_(action_count, 1),
          memory_(agent.memory(1)) {}

    int operator()(std::span<const float> obs, maskrl::Mask<action_count> m) {
        for (int k = 0; k < NavEnv::observation_size; ++k) obs_(k, 0) = obs[k];
        for (int a = 0; a < action_count; ++a) mask_(a, 0) = m.allowed(a);
        int action = 0;
        maskrl::Rng* const rng = &rng_;
        const int slot = 0;
        agent_->act(obs_, mask_, {&rng, 1}, deterministic_, {&action, 1}, {&slot, 1}, memory_,
                    ws_);
        return action;
    }

  private:
    const NavPolicy* agent_;
    maskrl::Rng rng_;
    bool deterministic_;
    maskrl::Matrix obs_;
    maskrl::MaskMatrix mask_;
    NavPolicy::Memory memory_;
    NavPolicy::Workspace ws_;
};

/// One map's search.
struct SearchRun {
    SearchResult result;
    std::optional<SearchTrace> trace;  ///< for the first `pictures` maps
};

/// The seeds of map i's search (environment and exploration) and of its policy's sampling,
/// derived from the run's seed alone, so that threads never change a result.
inline std::pair<std::uint64_t, std::uint64_t> search_seeds(std::uint64_t seed, int i) {
    maskrl::Rng r(seed ^ 0x5ea7c4ULL);
    std::uint64_t env = 0, policy = 0;
    for (int k = 0; k <= i; ++k) {
        env = r.split();
        policy = r.split();
    }
    return {env, policy};
}

/// Runs the searches of `o` with `agent`, `threads` at a time; the tasks are
/// search_tasks(o.seed, o.maps).
inline std::vector<SearchRun> run_searches(const NavPolicy& agent,
                                           const SearchOptions& o) {
    const auto tasks = search_tasks(o.seed, o.maps);
    std::vector<SearchRun> runs(tasks.size());
    SearchConfig config;
    config.targets = o.targets;
    config.decision_steps = o.decision_steps;
    config.stall_escape = o.stall_escape;
    config.contact = o.contact;
    config.physics = physics_factory(o.physics);
    std::atomic<int> finished = 0;
    std::atomic<long long> steps = 0;
    const auto start = std::chrono::steady_clock::now();
    std::atomic<long long> last_print_ms = 0;
    auto one = [&](int i) {
        const auto [env_seed, policy_seed] = search_seeds(o.seed, i);
        ActorPolicy policy(agent, policy_seed, o.deterministic);
        SearchRun& run = runs[static_cast<std::size_t>(i)];
        if (i < o.pictures) run.trace.emplace();
        run.result = run_search(tasks[static_cast<std::size_t>(i)], env_seed, policy,
                                             config, run.trace ? &*run.trace : nullptr);
        const int done = ++finished;
        steps += run.result.steps;
        const auto now = std::chrono::steady_clock::now();
        const long long ms =
            std::chrono::duration_cast<std::chrono::milliseconds>(now - start).count();
        long long last = last_print_ms.load();
        if (o.progress_seconds > 0 && ms - last >= 1000 * o.progress_seconds &&
            last_print_ms.compare_exchange_strong(last, ms))
            std::fprintf(stderr, "search: %d/%d maps done | %lld steps | %.0f steps/s\n", done,
                         o.maps, steps.load(), steps.load() / (ms / 1000.0));
    };
    maskrl::ThreadTeam team(o.threads);
    // One lane per thread, the maps interleaved so that each thread gets a share of every part
    // of the list.
    const int threads = team.size();
    const int per_thread = (o.maps + threads - 1) / threads;
    auto lane = [&](int t) {
        for (int k = 0; k < per_thread; ++k) {
            const int i = k * threads + t;
            if (i < o.maps) one(i);
        }
    };
    team.parallel_for(threads, lane);
    return runs;
}

/// search.json.
inline json search_report(const std::vector<SearchRun>& runs) {
    const double n = static_cast<double>(runs.size());
    double ok = 0, s = 0, s2 = 0, explored = 0, seen = 0;
    json episodes = json::array();
    for (std::size_t i = 0; i < runs.size(); ++i) {
        const SearchResult& r = runs[i].result;
        ok += r.success;
        s += static_cast<double>(r.steps);
        s2 += static_cast<double>(r.steps) * static_cast<double>(r.steps);
        explored += r.explored_fraction;
        seen += r.first_detection_step >= 0;
        episodes.push_back({{"map", i},
                            {"success", r.success},
                            {"steps", r.steps},
                            {"explored_fraction", r.explored_fraction},
                            {"first_detection_step", r.first_detection_step},
                            {"detections", r.detections},
                            {"exploration_targets", r.exploration_targets},
                            {"dropped_estimates", r.dropped_estimates},
                            {"estimate_error", r.estimate_error},
                            {"explored_all", r.explored_all},
                            {"collision_steps", r.collision_steps}});
    }
    const double mean = s / n;
    return {{"episodes", runs.size()},
            {"success_rate", ok / n},
            {"steps_mean", mean},
            {"steps_std", std::sqrt(std::max(0.0, s2 / n - mean * mean))},
            {"explored_fraction_mean", explored / n},
            {"seen_rate", seen / n},
            {"step_limit", search_step_limit},
            {"per_map", episodes}};
}

}  // namespace nav_example
