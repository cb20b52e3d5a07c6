#pragma once
// `maskrl-nav train --eval-every K`: the current policy evaluated every K steps on a fixed set
// of maps, on a thread of its own, while training goes on.
//
// The evaluation sees a copy of the policy taken when it is due, maps from its own seed (never
// the training generator) and the evaluation reward, so its result depends on that copy and the
// seed only: training is the same, bit for bit, with or without it, and a run gives the same
// figures on every repetition. Running on the other core, it costs the training only the time it
// waits when the next evaluation is due before the last one has finished (and at stage ends,
// where the checkpoint waits for it).

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <exception>
#include <future>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/policy.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "evaluate.hpp"
#include "nav_policy.hpp"
#include "settings.hpp"

namespace nav_example {

/// The summary of one periodic evaluation.
struct PeriodicEvalResult {
    long long total_steps = 0;     ///< training steps of the evaluated policy
    int episodes = 0;              ///< maps evaluated
    double success_rate = 0;       ///< share of the maps whose target was reached
    double reward_mean = 0;        ///< mean evaluation reward (1000 on success, -1 per contact step)
    double length_mean = 0;        ///< mean episode length (steps)
    double contact_steps_mean = 0; ///< mean steps with a touch sensor pressed
    /// Shares of the maps that failed by each cause (FailureCause order: pressed on an
    /// obstacle, wedged, parked near the target, parked elsewhere, still moving).
    std::array<double, 5> failure_shares{};
    /// The critic's mean value (training reward) over the states within near_target_m of the
    /// target, NaN where no episode came that close.
    double value_near_target = 0;
};

/// The causes of PeriodicEvalResult::failure_shares, in order.
inline constexpr std::array<FailureCause, 5> periodic_failure_causes{
    FailureCause::pressed_on_obstacle, FailureCause::wedged, FailureCause::parked_near_target,
    FailureCause::parked_elsewhere, FailureCause::moving};

/// The evaluation options of the periodic evaluation: sampled actions with the agent's mask,
/// one thread, no progress lines.
inline NavEvaluateOptions periodic_eval_options(const PeriodicEvalSettings& s, MaskKind mask,
                                                int decision_steps, bool stall_escape,
                                                maskrl::envs::nav::ContactModel contact,
                                                PhysicsModel physics = PhysicsModel::kinematic) {
    NavEvaluateOptions o;
    o.contact = contact;
    o.physics = physics;
    o.decision_steps = decision_steps;
    o.stall_escape = stall_escape;
    o.seed = s.seed;
    o.episodes_per_set = s.maps_per_set;
    o.mask = mask;
    o.deterministic = false;
    o.threads = 1;
    o.progress_seconds = 0;
    o.value_radius = near_target_m;
    return o;
}

/// Runs `policy` on the periodic evaluation's maps (in the calling thread).
inline PeriodicEvalResult run_periodic_eval(const std::optional<NavPolicy>& policy,
                                            const NavEvaluateOptions& options,
                                            long long total_steps) {
    const NavEvaluationResult ev = evaluate(policy, options);
    std::vector<const maskrl::envs::nav::EpisodeInfo*> all;
    for (const auto& e : ev.episodes) all.push_back(&e);
    const json s = summarise(all);  // the figures eval.json reports
    std::array<double, 5> shares{};
    for (std::size_t i = 0; i < ev.episodes.size(); ++i) {
        const FailureCause c = failure_cause(ev.episodes[i], ev.ends[i]);
        for (std::size_t k = 0; k < shares.size(); ++k)
            if (periodic_failure_causes[k] == c) shares[k] += 1.0;
    }
    for (double& x : shares) x /= static_cast<double>(std::max<std::size_t>(ev.episodes.size(), 1));
    return {.total_steps = total_steps,
            .episodes = s["episodes"].get<int>(),
            .success_rate = s["success_rate"].get<double>(),
            .reward_mean = s["reward_mean"].get<double>(),
            .length_mean = s["length_mean"].get<double>(),
            .contact_steps_mean = s["collision_steps_mean"].get<double>(),
            .failure_shares = shares,
            .value_near_target = ev.value_near_target()};
}

/// One evaluation in flight at a time, on its own thread, over a copy of the policy.
class PeriodicEvaluator {
  public:
    PeriodicEvaluator(const PeriodicEvalSettings& settings, MaskKind mask, int decision_steps,
                      bool stall_escape, maskrl::envs::nav::ContactModel contact,
                      PhysicsModel physics)
        : options_(periodic_eval_options(settings, mask, decision_steps, stall_escape, contact,
                                         physics)) {}
    PeriodicEvaluator(const PeriodicEvaluator&) = delete;
    PeriodicEvaluator& operator=(const PeriodicEvaluator&) = delete;
    ~PeriodicEvaluator() {
        if (job_.valid()) job_.wait();  // never leave the thread running past the training
    }

    /// Whether an evaluation is in flight.
    bool busy() const { return job_.valid(); }
    /// Whether the evaluation in flight has finished (its result can be taken at no wait).
    bool ready() const {
        return job_.valid() && job_.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
    }

    /// Starts evaluating a copy of `policy` (trained for `total_steps` steps); none may be in
    /// flight.
    void start(NavPolicy policy, long long total_steps) {
        snapshot_ = std::move(policy);
        job_ = std::async(std::launch::async, [this, total_steps] {
            return run_periodic_eval(snapshot_, options_, total_steps);
        });
    }

    /// Waits for the evaluation in flight and returns its result with the policy it evaluated
    /// (an exception of the evaluation is thrown here, in the training's thread).
    std::pair<PeriodicEvalResult, NavPolicy> take() {
        PeriodicEvalResult r = job_.get();
        return {r, std::move(*snapshot_)};
    }

  private:
    NavEvaluateOptions options_;
    std::optional<NavPolicy> snapshot_;
    std::future<PeriodicEvalResult> job_;
};

}  // namespace nav_example
