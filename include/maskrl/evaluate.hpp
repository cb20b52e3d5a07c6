#pragma once
/// \file
/// Evaluating a trained policy on an environment, with its mask or without it.
///
/// `evaluate(policy, env, options)` runs whole episodes, one observation at a time, and
/// reports each episode's return, length and success. With `use_mask = false` the policy acts
/// on its own logits alone (every action open to it) while the environment's mask is still
/// read, so that the actions it would have forbidden are counted: Huang and Ontañón's "masking
/// removed" evaluation, and sb3-contrib's `evaluate_policy(use_masking=False)`. The
/// environment receives those actions as chosen.

#include <algorithm>
#include <array>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/environment.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// How to evaluate.
struct EvaluateOptions {
    int episodes = 10;                  ///< episodes to run
    std::uint64_t seed = 0;             ///< fixes the episodes' seeds and the sampling
    bool deterministic = true;          ///< the most probable allowed action, or sampled
    bool use_mask = true;               ///< act under the environment's mask, or without it
    long long max_episode_steps = 1'000'000;  ///< an episode still running here is cut
};

/// What an evaluation measured, one entry per episode.
struct EvaluationResult {
    std::vector<double> returns;       ///< sum of rewards
    std::vector<long long> lengths;    ///< steps
    std::vector<char> successes;       ///< the environment's success() (0 without it)
    std::vector<char> cut;             ///< ended by max_episode_steps, not by the environment
    long long invalid_actions = 0;     ///< actions the mask forbade (only when use_mask = false)
    long long steps = 0;               ///< steps over all episodes

    /// Mean of the returns.
    double mean_return() const {
        return returns.empty() ? 0.0
                               : std::accumulate(returns.begin(), returns.end(), 0.0) /
                                     static_cast<double>(returns.size());
    }
    /// Share of successful episodes.
    double success_rate() const {
        return successes.empty() ? 0.0
                                 : static_cast<double>(std::count(successes.begin(),
                                                                  successes.end(), 1)) /
                                       static_cast<double>(successes.size());
    }
};

/// Runs `options.episodes` episodes of `env` with `policy` (episode k is reset with the k-th
/// seed drawn from `options.seed`) and reports them. Throws std::invalid_argument when the
/// policy does not fit the environment or an option is out of range.
template <Environment E>
EvaluationResult evaluate(const ActorCritic& policy, E env, const EvaluateOptions& options = {}) {
    constexpr int n_obs = E::observation_size, n_actions = E::action_count;
    if (policy.observation_size() != n_obs || policy.action_count() != n_actions)
        throw std::invalid_argument(
            "maskrl::evaluate: the policy takes " + std::to_string(policy.observation_size()) +
            " observation values and has " + std::to_string(policy.action_count()) +
            " actions; the environment has " + std::to_string(n_obs) + " and " +
            std::to_string(n_actions));
    if (options.episodes < 0 || options.max_episode_steps < 1)
        throw std::invalid_argument("maskrl::evaluate: episodes must be >= 0 and "
                                    "max_episode_steps >= 1");
    Rng seeds(options.seed), sampler(options.seed ^ 0x6576616c75617465ULL);
    std::array<float, n_obs> observation{};
    EvaluationResult result;
    for (int k = 0; k < options.episodes; ++k) {
        env.reset(seeds.split(), observation);
        double episode_return = 0.0;
        long long length = 0;
        bool ended = false;
        while (!ended && length < options.max_episode_steps) {
            const Mask<n_actions> allowed = action_mask_of(env);
            require_any_allowed(allowed, 0, length);
            const Mask<n_actions> offered = options.use_mask ? allowed : Mask<n_actions>::all();
            const int action = options.deterministic
                                   ? policy.act_greedy(observation, offered)
                                   : policy.act_sampled(observation, offered, sampler);
            if (!allowed.allowed(action)) ++result.invalid_actions;
            const StepResult r = env.step(action, observation);
            episode_return += r.reward;
            ++length;
            ended = r.terminated || r.truncated;
        }
        result.returns.push_back(episode_return);
        result.lengths.push_back(length);
        char success = 0;
        if constexpr (ReportsSuccess<E>) success = ended && env.success() ? 1 : 0;
        result.successes.push_back(success);
        result.cut.push_back(ended ? 0 : 1);
        result.steps += length;
    }
    return result;
}

}  // namespace maskrl
