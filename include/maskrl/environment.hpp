#pragma once
/// \file
/// The environment concept: what maskrl needs from a task to train a policy on it.
///
/// An environment has a compile-time observation size and number of discrete actions, and
/// writes its observations into a buffer the caller owns (so vectorised stepping allocates
/// nothing). `terminated` (the task ended: success or failure) and `truncated` (a time limit
/// cut the episode) are kept apart, as in Gymnasium, because only truncation bootstraps.
///
/// Optional parts, detected at compile time:
///  - `Mask<action_count> action_mask() const`: the actions allowed in the current state
///    (without it every action is allowed);
///  - `bool success() const`: whether the episode that just ended reached its goal.

#include <concepts>
#include <cstdint>
#include <span>

#include "maskrl/mask.hpp"

namespace maskrl {

/// What one step returns.
struct StepResult {
    float reward = 0.0f;     ///< reward for this transition
    bool terminated = false; ///< the task ended (goal reached, failure): do not bootstrap
    bool truncated = false;  ///< an outside limit cut the episode: bootstrap from the last state
};

/// A discrete-action environment: `observation_size` floats per observation, `action_count`
/// actions; `reset(seed, obs)` starts an episode and writes the first observation into `obs`;
/// `step(action, obs)` applies an action, writes the next observation and returns the result.
template <class E>
concept Environment = requires(E& env, std::uint64_t seed, int action, std::span<float> obs) {
    { E::observation_size } -> std::convertible_to<int>;
    { E::action_count } -> std::convertible_to<int>;
    requires E::observation_size > 0;
    requires E::action_count >= 1 && E::action_count <= 64;
    { env.reset(seed, obs) } -> std::same_as<void>;
    { env.step(action, obs) } -> std::same_as<StepResult>;
};

/// An environment that says which actions are allowed in its current state.
template <class E>
concept MaskedEnvironment = Environment<E> && requires(const E& env) {
    { env.action_mask() } -> std::same_as<Mask<E::action_count>>;
};

/// An environment that reports whether the episode that just ended was a success.
template <class E>
concept ReportsSuccess = Environment<E> && requires(const E& env) {
    { env.success() } -> std::convertible_to<bool>;
};

/// The environment's mask, or every action allowed if it has none.
template <Environment E>
Mask<E::action_count> action_mask_of(const E& env) {
    if constexpr (MaskedEnvironment<E>) {
        return env.action_mask();
    } else {
        return Mask<E::action_count>::all();
    }
}

}  // namespace maskrl
