#pragma once
/// \file
/// Generalised advantage estimation with terminations and truncations kept apart.

#include <cstddef>
#include <span>
#include <stdexcept>

namespace maskrl {

/// How a rollout step ended its episode.
enum class StepEnd : unsigned char { none = 0, terminated = 1, truncated = 2 };

/// GAE(gamma, lambda) over a rollout of `steps` x `n_envs` transitions stored step-major
/// (index t * n_envs + e).
///  - `values`: V(s_t); `last_values`: V of the observation after the last step, per env;
///  - `ends`: how step t ended; on truncation, `bootstrap_values` holds V(final observation)
///    (the state the time limit cut), on termination the next value is 0;
///  - writes `advantages` and `returns` (= advantages + values).
inline void compute_gae(std::span<const float> rewards, std::span<const float> values,
                        std::span<const StepEnd> ends, std::span<const float> bootstrap_values,
                        std::span<const float> last_values, int n_envs, float gamma,
                        float gae_lambda, std::span<float> advantages, std::span<float> returns) {
    const std::size_t n = rewards.size();
    if (n_envs <= 0 || n % static_cast<std::size_t>(n_envs) != 0 || values.size() != n ||
        ends.size() != n || bootstrap_values.size() != n || advantages.size() != n ||
        returns.size() != n || last_values.size() != static_cast<std::size_t>(n_envs))
        throw std::invalid_argument("compute_gae: inconsistent buffer sizes");
    const std::size_t steps = n / n_envs;
    for (int e = 0; e < n_envs; ++e) {
        float next_advantage = 0.0f;
        float next_value = last_values[e];
        for (std::size_t t = steps; t-- > 0;) {
            const std::size_t i = t * n_envs + e;
            float delta = 0.0f;
            if (ends[i] == StepEnd::terminated) {
                delta = rewards[i] - values[i];
                next_advantage = 0.0f;
            } else if (ends[i] == StepEnd::truncated) {
                delta = rewards[i] + gamma * bootstrap_values[i] - values[i];
                next_advantage = 0.0f;
            } else {
                delta = rewards[i] + gamma * next_value - values[i];
            }
            next_advantage = delta + gamma * gae_lambda * next_advantage;
            advantages[i] = next_advantage;
            returns[i] = next_advantage + values[i];
            next_value = values[i];
        }
    }
}

}  // namespace maskrl
