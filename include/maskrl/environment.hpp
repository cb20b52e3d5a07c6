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
///
/// A mask declared almost right would otherwise be silently ignored and the policy trained
/// without it, so anything mask-like that does not match that signature exactly (sb3-contrib's
/// name `action_masks`, `get_action_mask`, a non-const `action_mask()`, another return type,
/// a `Mask` of another size) is a compile error naming the expected signature, unless the
/// environment states `static constexpr bool has_action_mask = false;`.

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

namespace detail {

template <class>
inline constexpr bool always_false = false;

// Names a user may have meant as maskrl's mask, whatever their signature.
template <class E>
concept has_member_action_mask = requires { &E::action_mask; } || requires(E& e) {
    e.action_mask();
};
template <class E>
concept has_member_action_masks = requires { &E::action_masks; } || requires(E& e) {
    e.action_masks();
};
template <class E>
concept has_member_get_action_mask = requires { &E::get_action_mask; } || requires(E& e) {
    e.get_action_mask();
};

}  // namespace detail

/// Whether `E` says it has no mask (`static constexpr bool has_action_mask = false;`).
template <class E>
concept DeclaresNoMask = requires {
    { E::has_action_mask } -> std::convertible_to<bool>;
} && !E::has_action_mask;

/// Checks at compile time that `E`'s mask, if it has anything that looks like one, is declared
/// exactly as maskrl reads it; each mistake is a compile error that says what is expected.
/// Always true when it compiles (VecEnv and Ppo assert it).
template <Environment E>
consteval bool mask_declared_correctly() {
    if constexpr (DeclaresNoMask<E> || MaskedEnvironment<E>) {
        return true;
    } else if constexpr (detail::has_member_action_masks<E>) {
        static_assert(detail::always_false<E>,
                      "maskrl: the environment has action_masks() (sb3-contrib's name); maskrl "
                      "reads `maskrl::Mask<action_count> action_mask() const` (or state "
                      "`static constexpr bool has_action_mask = false;`)");
    } else if constexpr (detail::has_member_get_action_mask<E>) {
        static_assert(detail::always_false<E>,
                      "maskrl: the environment has get_action_mask(); maskrl reads "
                      "`maskrl::Mask<action_count> action_mask() const` (or state "
                      "`static constexpr bool has_action_mask = false;`)");
    } else if constexpr (detail::has_member_action_mask<E>) {
        if constexpr (requires(E& e) { e.action_mask(); } &&
                      !requires(const E& e) { e.action_mask(); }) {
            static_assert(detail::always_false<E>,
                          "maskrl: the environment's action_mask() is not const; expected "
                          "`maskrl::Mask<action_count> action_mask() const`");
        } else {
            static_assert(detail::always_false<E>,
                          "maskrl: the environment's action_mask() does not return "
                          "maskrl::Mask<action_count> (another type, or a Mask of another size); "
                          "expected `maskrl::Mask<action_count> action_mask() const`");
        }
    } else if constexpr (requires { E::has_action_mask; }) {
        static_assert(detail::always_false<E>,
                      "maskrl: the environment says has_action_mask = true but has no "
                      "`maskrl::Mask<action_count> action_mask() const`");
    }
    return true;
}

/// The environment's mask, or every action allowed if it has none.
template <Environment E>
Mask<E::action_count> action_mask_of(const E& env) {
    static_assert(mask_declared_correctly<E>());
    if constexpr (MaskedEnvironment<E> && !DeclaresNoMask<E>) {
        return env.action_mask();
    } else {
        return Mask<E::action_count>::all();
    }
}

}  // namespace maskrl
