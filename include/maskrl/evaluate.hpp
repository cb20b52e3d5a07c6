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
///
/// The checks are training's (VecEnv's), with the same error types: a NaN or infinite
/// observation or reward raises NonFiniteError, a write past the observation's end
/// std::out_of_range, a mask (or a component's) that allows nothing AllMaskedError; each names
/// the episode and its step.

#include <algorithm>
#include <cstdint>
#include <memory>
#include <numeric>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/observation_normalizer.hpp"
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
    /// Applied, frozen, to every observation before the policy sees it: the statistics of a
    /// run trained with normalize_observations (Ppo::observation_normalizer()); none if null.
    const ObservationNormalizer* observation_normalizer = nullptr;
};

/// What an evaluation measured, one entry per episode.
struct EvaluationResult {
    std::vector<double> returns;       ///< sum of rewards
    std::vector<long long> lengths;    ///< steps
    std::vector<char> successes;       ///< the environment's success() (0 without it)
    std::vector<char> cut;             ///< ended by max_episode_steps, not by the environment
    long long invalid_actions = 0;     ///< actions with a choice the mask forbade (use_mask off)
    /// Per episode: the invalid actions the environment reported (StepResult::invalid_actions,
    /// its own definition, which may differ from a forbidden choice of the mask's).
    std::vector<long long> reported_invalid;
    long long steps = 0;               ///< steps over all episodes

    /// Actions with a choice the mask forbade, per episode.
    double invalid_actions_per_episode() const {
        return returns.empty() ? 0.0
                               : static_cast<double>(invalid_actions) /
                                     static_cast<double>(returns.size());
    }
    /// Mean of reported_invalid.
    double reported_invalid_per_episode() const {
        return reported_invalid.empty()
                   ? 0.0
                   : static_cast<double>(std::accumulate(reported_invalid.begin(),
                                                         reported_invalid.end(), 0LL)) /
                         static_cast<double>(reported_invalid.size());
    }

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

namespace detail {

/// Throws std::invalid_argument when a policy of `n_obs` inputs acting in `space` does not fit
/// `env`, or an option is out of range.
template <Environment E>
void check_evaluation(int n_obs, const ActionSpace& space, const E& env,
                      const EvaluateOptions& options) {
    if (space.nvec.empty())
        throw std::logic_error("maskrl::evaluate: a default-constructed policy (it has no "
                               "networks)");
    if (n_obs != observation_size_of(env) || space != action_space_of(env))
        throw std::invalid_argument("maskrl::evaluate: the policy takes " +
                                    std::to_string(n_obs) + " observation values and acts in " +
                                    space.describe() + "; the environment has " +
                                    std::to_string(observation_size_of(env)) + " and " +
                                    action_space_of(env).describe());
    if (options.episodes < 0 || options.max_episode_steps < 1)
        throw std::invalid_argument("maskrl::evaluate: episodes must be >= 0 and "
                                    "max_episode_steps >= 1");
    if (options.observation_normalizer && options.observation_normalizer->size() != n_obs)
        throw std::invalid_argument("maskrl::evaluate: the observation statistics are of " +
                                    std::to_string(options.observation_normalizer->size()) +
                                    " values, the policy takes " + std::to_string(n_obs));
}

/// The evaluation loop for any policy: `logits_of(observation column)` returns the actor's
/// logits for the next step (a recurrent policy advances its state there), and
/// `begin_episode()` runs before each episode's first step.
template <Environment E, class LogitsOf, class BeginEpisode>
EvaluationResult run_evaluation(E& env, const EvaluateOptions& options, LogitsOf&& logits_of,
                                BeginEpisode&& begin_episode) {
    static_assert(mask_declared_correctly<E>());
    const int n_obs = observation_size_of(env);
    const ActionSpace space = action_space_of(env);
    Rng seeds(options.seed), sampler(options.seed ^ 0x6576616c75617465ULL);
    // the observation and one guard slot past it, checked as training checks it
    std::vector<float> buffer(static_cast<std::size_t>(n_obs) + 1, observation_guard_value());
    const std::span<float> observation(buffer.data(), static_cast<std::size_t>(n_obs));
    const auto mask_size = static_cast<std::size_t>(space.size());
    MaskBuffer allowed(mask_size);
    const std::span<bool> allowed_span = allowed;
    std::vector<int> action(static_cast<std::size_t>(space.components()));
    Matrix obs_column(n_obs, 1), normalized_column(n_obs, 1);
    MaskMatrix mask_column(space.size(), 1);
    MaskedCategorical dist;
    EvaluationResult result;
    for (int k = 0; k < options.episodes; ++k) {
        long long length = 0;
        const auto name = [&] { return "maskrl::evaluate: the environment (episode " +
                                       std::to_string(k) + ")"; };
        env.reset(seeds.split(), observation);
        check_observation_guard(buffer.back(), n_obs, "reset()", 0, name);
        check_finite_step(observation, 0.0f, 0, name);
        begin_episode();
        double episode_return = 0.0;
        long long reported_invalid = 0;
        bool ended = false;
        while (!ended && length < options.max_episode_steps) {
            for (int i = 0; i < n_obs; ++i) obs_column(i, 0) = observation[i];
            if (options.observation_normalizer) {
                options.observation_normalizer->normalize(obs_column, normalized_column);
                obs_column = normalized_column;
            }
            const Matrix& logits = logits_of(obs_column);
            if constexpr (ConditionalMaskedEnvironment<E>) {
                // the logits once, then each component under the mask its turn gives
                const auto mask_of = [&](std::span<const int> chosen, int c, std::span<bool> m) {
                    call_action_mask(env, chosen, c, m);
                };
                // Without the mask an earlier choice may be one the mask forbade, and then
                // nothing may be allowed after it: that action is invalid (counted below), not
                // a mask that allows nothing in a state the policy reached legally.
                const auto on_empty = [&](int c) {
                    bool earlier_invalid = false;
                    for (int j = 0, offset = 0; j < c; offset += space.nvec[j++])
                        earlier_invalid |=
                            !allowed_span[static_cast<std::size_t>(offset + action[j])];
                    if (options.use_mask || !earlier_invalid)
                        throw AllMaskedError::in_evaluation(k, length, c);
                };
                choose_conditional(dist, logits, space, allowed_span, mask_column,
                                   options.use_mask, options.deterministic ? nullptr : &sampler,
                                   std::span<int>(action), mask_of, on_empty);
            } else {
                write_mask_of(env, allowed_span);
                for (int c = 0, offset = 0; c < space.components(); offset += space.nvec[c++]) {
                    const auto first = allowed_span.begin() + offset;
                    if (std::none_of(first, first + space.nvec[c], [](bool b) { return b; }))
                        throw AllMaskedError::in_evaluation(k, length,
                                                            space.components() > 1 ? c : -1);
                }
                for (std::size_t a = 0; a < mask_size; ++a)
                    mask_column(static_cast<Eigen::Index>(a), 0) =
                        !options.use_mask || allowed_span[a];
                dist.compute(logits, mask_column, space.nvec);
                if (options.deterministic)
                    dist.argmax(0, action);
                else
                    dist.sample(0, sampler, action);
            }
            for (int c = 0, offset = 0; c < space.components(); offset += space.nvec[c++])
                if (!allowed_span[static_cast<std::size_t>(offset + action[c])]) {
                    ++result.invalid_actions;
                    break;
                }
            const StepResult r = step_of(env, action, observation);
            ++length;
            check_observation_guard(buffer.back(), n_obs, "step()", length, name);
            check_finite_step(observation, r.reward, length, name);
            if (r.invalid_actions < 0)
                throw std::invalid_argument(name() + " reported " +
                                            std::to_string(r.invalid_actions) +
                                            " invalid actions at episode step " +
                                            std::to_string(length) + ", expected >= 0");
            episode_return += r.reward;
            reported_invalid += r.invalid_actions;
            ended = r.terminated || r.truncated;
        }
        result.returns.push_back(episode_return);
        result.lengths.push_back(length);
        result.reported_invalid.push_back(reported_invalid);
        char success = 0;
        if constexpr (ReportsSuccess<E>) success = ended && env.success() ? 1 : 0;
        result.successes.push_back(success);
        result.cut.push_back(ended ? 0 : 1);
        result.steps += length;
    }
    return result;
}

}  // namespace detail

/// Runs `options.episodes` episodes of `env` with `policy` (episode k is reset with the k-th
/// seed drawn from `options.seed`) and reports them. Throws std::invalid_argument when the
/// policy does not fit the environment or an option is out of range.
template <Environment E>
EvaluationResult evaluate(const ActorCritic& policy, E env, const EvaluateOptions& options = {}) {
    detail::check_evaluation(policy.observation_size(), policy.action_space(), env, options);
    policy.require_grid_of(env, "maskrl::evaluate");
    MlpWorkspace ws;
    return detail::run_evaluation(
        env, options, [&](const Matrix& obs) -> const Matrix& { return policy.actor().forward(obs, ws); },
        [] {});
}

}  // namespace maskrl
