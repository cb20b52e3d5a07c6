#pragma once
/// \file
/// The environment concept: what maskrl needs from a task to train a policy on it.
///
/// An environment writes its observations into a buffer the caller owns (so vectorised
/// stepping allocates nothing) and keeps `terminated` (the task ended: success or failure)
/// apart from `truncated` (a time limit cut the episode), as Gymnasium does, because only
/// truncation bootstraps. It comes in one of two shapes:
///
///  - sizes fixed at compile time (StaticEnvironment): `static constexpr int observation_size`
///    and `static constexpr int action_count` (1 to 65 536 actions, one Discrete space),
///    `step(int action, obs)`, and optionally `Mask<action_count> action_mask() const`;
///  - sizes known when it is built (DynamicEnvironment): `int observation_size() const` and
///    `ActionSpace action_space() const` (Discrete, MultiDiscrete or MultiBinary),
///    `step(std::span<const int> action, obs)` with one choice per component (or
///    `step(int, obs)` for a Discrete space), and optionally a mask:
///    `void action_mask(std::span<bool> mask) const` fills the flat mask (every entry true on
///    entry), or, for masks where a component's choices depend on those already made,
///    `void action_mask(std::span<const int> chosen, int component, std::span<bool> mask)
///    const` fills component `component`'s entries given the choices `chosen` of the
///    components before it.
///
/// Both have `void reset(std::uint64_t seed, std::span<float> obs)` and may report
/// `bool success() const` for the episode that just ended.
///
/// A mask declared almost right would otherwise be silently ignored and the policy trained
/// without it, so anything mask-like that does not match a signature above exactly (sb3-contrib's
/// name `action_masks`, `get_action_mask`, a non-const `action_mask()`, another return type,
/// a `Mask` of another size) is a compile error naming the expected signature, unless the
/// environment states `static constexpr bool has_action_mask = false;`.

#include <concepts>
#include <cstdint>
#include <span>
#include <string>

#include "maskrl/action_space.hpp"
#include "maskrl/mask.hpp"

namespace maskrl {

/// What one step returns.
struct StepResult {
    float reward = 0.0f;     ///< reward for this transition
    bool terminated = false; ///< the task ended (goal reached, failure): do not bootstrap
    bool truncated = false;  ///< an outside limit cut the episode: bootstrap from the last state
};

/// An environment with compile-time sizes: `observation_size` floats per observation,
/// `action_count` actions; `reset(seed, obs)` starts an episode and writes the first
/// observation into `obs`; `step(action, obs)` applies an action, writes the next observation
/// and returns the result.
template <class E>
concept StaticEnvironment = requires(E& env, std::uint64_t seed, int action, std::span<float> obs) {
    { E::observation_size } -> std::convertible_to<int>;
    { E::action_count } -> std::convertible_to<int>;
    requires E::observation_size > 0;
    requires E::action_count >= 1 && E::action_count <= 65536;
    { env.reset(seed, obs) } -> std::same_as<void>;
    { env.step(action, obs) } -> std::same_as<StepResult>;
};

/// An environment whose sizes are known when it is built (see the file comment).
template <class E>
concept DynamicEnvironment =
    requires(E& env, const E& cenv, std::uint64_t seed, std::span<float> obs) {
        { cenv.observation_size() } -> std::convertible_to<int>;
        { cenv.action_space() } -> std::same_as<ActionSpace>;
        { env.reset(seed, obs) } -> std::same_as<void>;
    } && (requires(E& env, std::span<const int> action, std::span<float> obs) {
        { env.step(action, obs) } -> std::same_as<StepResult>;
    } || requires(E& env, int action, std::span<float> obs) {
        { env.step(action, obs) } -> std::same_as<StepResult>;
    });

/// Any environment maskrl trains on.
template <class E>
concept Environment = StaticEnvironment<E> || DynamicEnvironment<E>;

/// A compile-time environment that says which actions are allowed in its current state.
template <class E>
concept MaskedEnvironment = StaticEnvironment<E> && requires(const E& env) {
    { env.action_mask() } -> std::same_as<Mask<E::action_count>>;
};

/// A run-time environment that fills its whole mask at once.
template <class E>
concept FlatMaskedEnvironment = DynamicEnvironment<E> && requires(const E& env, std::span<bool> m) {
    { env.action_mask(m) } -> std::same_as<void>;
};

/// A run-time environment whose mask for a component depends on the choices made before it.
template <class E>
concept ConditionalMaskedEnvironment =
    DynamicEnvironment<E> &&
    requires(const E& env, std::span<const int> chosen, int component, std::span<bool> m) {
        { env.action_mask(chosen, component, m) } -> std::same_as<void>;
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
template <class E>
consteval bool mask_declared_correctly() {
    if constexpr (DeclaresNoMask<E> || MaskedEnvironment<E> || FlatMaskedEnvironment<E> ||
                  ConditionalMaskedEnvironment<E>) {
        return true;
    } else if constexpr (DynamicEnvironment<E> &&
                         (detail::has_member_action_mask<E> ||
                          requires(E& e, std::span<bool> m) { e.action_mask(m); })) {
        static_assert(detail::always_false<E>,
                      "maskrl: the environment's action_mask does not match; a run-time "
                      "environment declares `void action_mask(std::span<bool> mask) const` or "
                      "`void action_mask(std::span<const int> chosen, int component, "
                      "std::span<bool> mask) const`");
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

/// Observations values of `env`.
template <Environment E>
int observation_size_of(const E& env) {
    if constexpr (StaticEnvironment<E>)
        return E::observation_size;
    else
        return static_cast<int>(env.observation_size());
}

/// The action space of `env` (Discrete(action_count) for a compile-time environment).
template <Environment E>
ActionSpace action_space_of(const E& env) {
    if constexpr (StaticEnvironment<E>)
        return ActionSpace::discrete(E::action_count);
    else
        return env.action_space();
}

/// Applies `action` (one choice per component) to `env`.
template <Environment E>
StepResult step_of(E& env, std::span<const int> action, std::span<float> obs) {
    if constexpr (requires(int a) { env.step(a, obs); })
        return env.step(action[0], obs);
    else
        return env.step(action, obs);
}

/// The environment's mask, or every action allowed if it has none.
template <StaticEnvironment E>
Mask<E::action_count> action_mask_of(const E& env) {
    static_assert(mask_declared_correctly<E>());
    if constexpr (MaskedEnvironment<E> && !DeclaresNoMask<E>) {
        return env.action_mask();
    } else {
        return Mask<E::action_count>::all();
    }
}

/// Writes the mask of a compile-time or flat-masked environment into `mask` (action-space
/// size entries); every entry allowed without a mask. Conditional masks are filled one
/// component at a time by the caller.
template <Environment E>
void write_mask_of(const E& env, std::span<bool> mask) {
    static_assert(mask_declared_correctly<E>());
    if constexpr (StaticEnvironment<E>) {
        const Mask<E::action_count> m = action_mask_of(env);
        for (int a = 0; a < E::action_count; ++a) mask[static_cast<std::size_t>(a)] = m.allowed(a);
    } else {
        for (bool& b : mask) b = true;
        if constexpr (FlatMaskedEnvironment<E> && !DeclaresNoMask<E>) env.action_mask(mask);
    }
}

}  // namespace maskrl
