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
///    `step(int action, obs)`, and optionally `Mask<action_count> action_mask() const` (or
///    returning `const Mask<action_count>&`, a cached mask);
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
/// An environment whose observation is a grid (planes of cells, for a convolutional policy)
/// says so with `static constexpr maskrl::GridShape observation_shape{C, H, W};` or
/// `maskrl::GridShape observation_shape() const`; the observation is then C * H * W values,
/// channel-major (GridShape), and grid_shape_of() checks the two sizes agree.
///
/// A mask declared almost right would otherwise be silently ignored and the policy trained
/// without it, so anything mask-like that is not exactly a form above (sb3-contrib's name
/// `action_masks`, `get_action_mask`, an overload set or a member template without an accepted
/// form, a non-const `action_mask()`, another return type or parameter list, a `Mask` of
/// another size, a data member, a free function, `has_action_mask = true` with no mask) is a
/// compile error naming the accepted forms for the environment's kind, unless the environment
/// states `static constexpr bool has_action_mask = false;`. The name is found whatever its
/// signature (see mask_declared_correctly()).

#include <bit>
#include <concepts>
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "maskrl/action_space.hpp"
#include "maskrl/detail/finite.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/grid_shape.hpp"
#include "maskrl/mask.hpp"

namespace maskrl {

/// What one step returns.
struct StepResult {
    float reward = 0.0f;     ///< reward for this transition
    bool terminated = false; ///< the task ended (goal reached, failure): do not bootstrap
    bool truncated = false;  ///< an outside limit cut the episode: bootstrap from the last state
    /// Invalid actions the step contained, as the environment defines them (0 for environments
    /// that have none): counted per episode (EpisodeRecord, EvaluationResult) and penalised
    /// by PpoConfig::invalid_action_penalty.
    int invalid_actions = 0;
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

/// Whether `E` says it has no mask (`static constexpr bool has_action_mask = false;`).
template <class E>
concept DeclaresNoMask = requires {
    { E::has_action_mask } -> std::convertible_to<bool>;
} && !E::has_action_mask;

namespace detail {

template <class>
inline constexpr bool always_false = false;

// Whether `&E::action_mask` converts to the member pointer type P: overload resolution against
// an exact signature, so it finds an accepted form inside an overload set, a constrained
// declaration or a base class, and never one that differs in a parameter, the return type or
// const.
template <class E, class P>
concept action_mask_as = requires { static_cast<P>(&E::action_mask); };

template <class E>
using StaticMaskByValue = Mask<E::action_count> (E::*)() const;
template <class E>
using StaticMaskByReference = const Mask<E::action_count>& (E::*)() const;
template <class E>
using FlatMaskForm = void (E::*)(std::span<bool>) const;
template <class E>
using ConditionalMaskForm = void (E::*)(std::span<const int>, int, std::span<bool>) const;

// One member of each name maskrl looks for: a class deriving from both this and E finds a
// name ambiguous exactly when E has a member of that name, whatever it is (a function, an
// overload set, a template, a data member, a type), so detection cannot be fooled by a
// signature. (An E declared `final` cannot be derived from; see names_member below.)
struct MaskNames {
    int action_mask, action_masks, get_action_mask;
};
template <class E>
struct MaskNameProbe : E, MaskNames {};

// Converts to any parameter type: a call with it finds a member of that many parameters.
struct AnyArgument {
    template <class T>
    operator T() const;
};
// Converts to nothing: only a template parameter accepts it, so a call with it finds a member
// template.
struct TemplateProbe {};

template <class T>
concept calls_0 = requires(T& e) { e.action_mask(); };
template <class T>
concept calls_1 = requires(T& e, AnyArgument a) { e.action_mask(a); };
template <class T>
concept calls_2 = requires(T& e, AnyArgument a) { e.action_mask(a, a); };
template <class T>
concept calls_3 = requires(T& e, AnyArgument a) { e.action_mask(a, a, a); };
template <class T>
concept calls_4 = requires(T& e, AnyArgument a) { e.action_mask(a, a, a, a); };
template <class E>
concept action_mask_is_template = requires(E& e, TemplateProbe t) { e.action_mask(t); } ||
                                  requires(E& e, TemplateProbe t) { e.action_mask(t, t); } ||
                                  requires(E& e, TemplateProbe t) { e.action_mask(t, t, t); };

template <class E>
concept names_action_mask =
    (std::is_class_v<E> && !std::is_final_v<E> &&
     !requires { typename std::type_identity<decltype(&MaskNameProbe<E>::action_mask)>::type; }) ||
    requires { &E::action_mask; } || calls_0<E> || calls_1<E> || calls_2<E> || calls_3<E> ||
    calls_4<E>;
template <class E>
concept names_action_masks =
    (std::is_class_v<E> && !std::is_final_v<E> &&
     !requires {
         typename std::type_identity<decltype(&MaskNameProbe<E>::action_masks)>::type;
     }) ||
    requires { &E::action_masks; } || requires(E& e) { e.action_masks(); } ||
    requires(E& e, AnyArgument a) { e.action_masks(a); };
template <class E>
concept names_get_action_mask =
    (std::is_class_v<E> && !std::is_final_v<E> &&
     !requires {
         typename std::type_identity<decltype(&MaskNameProbe<E>::get_action_mask)>::type;
     }) ||
    requires { &E::get_action_mask; } || requires(E& e) { e.get_action_mask(); };

// A free function action_mask(env, ...) found by argument-dependent lookup: maskrl never
// reads one, so it is a mistake. (No function of that name is declared in maskrl.)
template <class E>
concept free_action_mask = requires(const E& e, AnyArgument a) { action_mask(e); } ||
                           requires(const E& e, AnyArgument a) { action_mask(e, a); } ||
                           requires(const E& e, AnyArgument a) { action_mask(e, a, a); } ||
                           requires(const E& e, AnyArgument a) { action_mask(e, a, a, a); };

// The parts of a member function pointer type, to say which part of a near miss is wrong.
template <class P>
struct MemberFunction {
    static constexpr bool is_function = false;
};
template <class R, class C, class... A>
struct MemberFunction<R (C::*)(A...)> {
    static constexpr bool is_function = true, is_const = false;
    using Result = R;
    using Arguments = void(A...);
};
template <class R, class C, class... A>
struct MemberFunction<R (C::*)(A...) const> : MemberFunction<R (C::*)(A...)> {
    static constexpr bool is_const = true;
};
template <class R, class C, class... A>
struct MemberFunction<R (C::*)(A...) noexcept> : MemberFunction<R (C::*)(A...)> {};
template <class R, class C, class... A>
struct MemberFunction<R (C::*)(A...) const noexcept> : MemberFunction<R (C::*)(A...) const> {};

// The single action_mask's type, or void when the name is overloaded, a template or absent.
template <class E>
struct SingleActionMask {
    using Type = void;
};
template <class E>
    requires requires { typename std::type_identity<decltype(&E::action_mask)>::type; }
struct SingleActionMask<E> {
    using Type = decltype(&E::action_mask);
};

}  // namespace detail

/// A compile-time environment that says which actions are allowed in its current state:
/// `Mask<action_count> action_mask() const`, or the same returning `const Mask<action_count>&`.
template <class E>
concept MaskedEnvironment =
    StaticEnvironment<E> && !DeclaresNoMask<E> &&
    (detail::action_mask_as<E, detail::StaticMaskByValue<E>> ||
     detail::action_mask_as<E, detail::StaticMaskByReference<E>>);

/// A run-time environment that fills its whole mask at once:
/// `void action_mask(std::span<bool> mask) const`.
template <class E>
concept FlatMaskedEnvironment = DynamicEnvironment<E> && !DeclaresNoMask<E> &&
                                detail::action_mask_as<E, detail::FlatMaskForm<E>>;

/// A run-time environment whose mask for a component depends on the choices made before it:
/// `void action_mask(std::span<const int> chosen, int component, std::span<bool> mask) const`.
template <class E>
concept ConditionalMaskedEnvironment = DynamicEnvironment<E> && !DeclaresNoMask<E> &&
                                       detail::action_mask_as<E, detail::ConditionalMaskForm<E>>;

/// An environment that reports whether the episode that just ended was a success.
template <class E>
concept ReportsSuccess = Environment<E> && requires(const E& env) {
    { env.success() } -> std::convertible_to<bool>;
};

namespace detail {

// Overloads of action_mask beside an accepted form that a probe call can see: another number
// of parameters, or a non-const twin (which a call on a non-const environment would prefer).
template <class E>
consteval bool action_mask_has_extras() {
    if constexpr (MaskedEnvironment<E>) {
        return calls_1<E> || calls_2<E> || calls_3<E> || calls_4<E> ||
               action_mask_as<E, Mask<E::action_count> (E::*)()> ||
               action_mask_as<E, const Mask<E::action_count>& (E::*)()>;
    } else {
        constexpr bool flat = FlatMaskedEnvironment<E>;
        constexpr bool conditional = ConditionalMaskedEnvironment<E>;
        return calls_0<E> || calls_2<E> || calls_4<E> || (calls_1<E> && !flat) ||
               (calls_3<E> && !conditional) ||
               (flat && action_mask_as<E, void (E::*)(std::span<bool>)>) ||
               (conditional &&
                action_mask_as<E, void (E::*)(std::span<const int>, int, std::span<bool>)>);
    }
}

}  // namespace detail

// The accepted forms, as each compile error names them.
#define MASKRL_STATIC_MASK_FORMS                                                              \
    "; a compile-time environment declares exactly `maskrl::Mask<action_count> action_mask() " \
    "const` (or returning `const maskrl::Mask<action_count>&`), or states `static constexpr "  \
    "bool has_action_mask = false;`"
#define MASKRL_DYNAMIC_MASK_FORMS                                                             \
    "; a run-time environment declares exactly `void action_mask(std::span<bool> mask) "      \
    "const` or `void action_mask(std::span<const int> chosen, int component, "                 \
    "std::span<bool> mask) const`, or states `static constexpr bool has_action_mask = false;`"

// Refuses E's mask with `message` followed by the accepted forms for E's kind (a macro:
// static_assert takes only a string literal).
#define MASKRL_REFUSE_STATIC_MASK(message) \
    static_assert(detail::always_false<E>, "maskrl: " message MASKRL_STATIC_MASK_FORMS)
#define MASKRL_REFUSE_DYNAMIC_MASK(message) \
    static_assert(detail::always_false<E>, "maskrl: " message MASKRL_DYNAMIC_MASK_FORMS)
#define MASKRL_REFUSE_MASK(message)              \
    if constexpr (StaticEnvironment<E>)          \
        MASKRL_REFUSE_STATIC_MASK(message);      \
    else                                         \
        MASKRL_REFUSE_DYNAMIC_MASK(message)

/// Checks at compile time that `E`'s mask, if it has anything that looks like one, is declared
/// exactly as maskrl reads it; each mistake is a compile error that names the accepted forms
/// for E's kind. Always true when it compiles (VecEnv, Ppo, evaluate and act assert it).
///
/// Any member named `action_mask`, `action_masks` or `get_action_mask` (a function of another
/// signature, an overload set or a member template without an accepted form, a data member, a
/// type), a free function `action_mask(env, ...)`, or `has_action_mask = true` without an
/// accepted form, is refused; so is an accepted form beside overloads a probe call finds (of
/// another arity, a non-const twin). maskrl calls the accepted form through its exact member
/// pointer, so an overload it cannot see (a template of the same arity) is never called.
template <class E>
consteval bool mask_declared_correctly() {
    using Single = detail::MemberFunction<typename detail::SingleActionMask<E>::Type>;
    constexpr bool compile_time = StaticEnvironment<E>;
    constexpr bool accepted =
        compile_time ? MaskedEnvironment<E>
                     : FlatMaskedEnvironment<E> || ConditionalMaskedEnvironment<E>;
    if constexpr (DeclaresNoMask<E>) {
        return true;
    } else if constexpr (accepted) {
        if constexpr (detail::action_mask_has_extras<E>()) {
            MASKRL_REFUSE_MASK("the environment's action_mask has overloads beside the accepted "
                               "one (another arity or a non-const twin)");
        }
    } else if constexpr (detail::names_action_mask<E>) {
        if constexpr (detail::action_mask_is_template<E>) {
            MASKRL_REFUSE_MASK("the environment's action_mask is a member template");
        } else if constexpr (!requires { &E::action_mask; }) {
            MASKRL_REFUSE_MASK("the environment's action_mask is overloaded and no overload is "
                               "an accepted form");
        } else if constexpr (!Single::is_function) {
            MASKRL_REFUSE_MASK("the environment's action_mask is not a member function (a data "
                               "member?)");
        } else if constexpr (compile_time) {
            if constexpr (!std::is_same_v<typename Single::Arguments, void()>)
                MASKRL_REFUSE_STATIC_MASK("the environment's action_mask takes arguments, a "
                                          "compile-time mask takes none");
            else if constexpr (!Single::is_const)
                MASKRL_REFUSE_STATIC_MASK("the environment's action_mask() is not const");
            else
                MASKRL_REFUSE_STATIC_MASK("the environment's action_mask() does not return "
                                          "maskrl::Mask<action_count> (another type, or a Mask "
                                          "of another size)");
        } else {
            using Args = typename Single::Arguments;
            if constexpr (!std::is_same_v<Args, void(std::span<bool>)> &&
                          !std::is_same_v<Args, void(std::span<const int>, int, std::span<bool>)>)
                MASKRL_REFUSE_DYNAMIC_MASK("the environment's action_mask takes other "
                                           "parameters than an accepted form");
            else if constexpr (!Single::is_const)
                MASKRL_REFUSE_DYNAMIC_MASK("the environment's action_mask is not const");
            else
                MASKRL_REFUSE_DYNAMIC_MASK("the environment's action_mask does not return void");
        }
    } else if constexpr (detail::names_action_masks<E>) {
        MASKRL_REFUSE_MASK("the environment has action_masks (sb3-contrib's name)");
    } else if constexpr (detail::names_get_action_mask<E>) {
        MASKRL_REFUSE_MASK("the environment has get_action_mask");
    } else if constexpr (detail::free_action_mask<E>) {
        MASKRL_REFUSE_MASK("a free function action_mask(env, ...) is never read, the mask is a "
                           "member");
    } else if constexpr (requires { E::has_action_mask; }) {
        MASKRL_REFUSE_MASK("the environment says has_action_mask = true but has no accepted "
                           "action_mask (a misspelt name?)");
    }
    return true;
}

#undef MASKRL_REFUSE_MASK
#undef MASKRL_REFUSE_STATIC_MASK
#undef MASKRL_REFUSE_DYNAMIC_MASK
#undef MASKRL_STATIC_MASK_FORMS
#undef MASKRL_DYNAMIC_MASK_FORMS

namespace detail {

// Calls the accepted form through its exact member pointer, so no other overload can be
// chosen in its place (a non-const twin, a template).
template <class E>
    requires MaskedEnvironment<E>
Mask<E::action_count> call_action_mask(const E& env) {
    if constexpr (action_mask_as<E, StaticMaskByValue<E>>)
        return (env.*static_cast<StaticMaskByValue<E>>(&E::action_mask))();
    else
        return (env.*static_cast<StaticMaskByReference<E>>(&E::action_mask))();
}
template <class E>
    requires FlatMaskedEnvironment<E>
void call_action_mask(const E& env, std::span<bool> mask) {
    (env.*static_cast<FlatMaskForm<E>>(&E::action_mask))(mask);
}
template <class E>
    requires ConditionalMaskedEnvironment<E>
void call_action_mask(const E& env, std::span<const int> chosen, int component,
                      std::span<bool> mask) {
    (env.*static_cast<ConditionalMaskForm<E>>(&E::action_mask))(chosen, component, mask);
}

}  // namespace detail

/// Observations values of `env`.
template <Environment E>
int observation_size_of(const E& env) {
    if constexpr (StaticEnvironment<E>)
        return E::observation_size;
    else
        return static_cast<int>(env.observation_size());
}

/// Whether `E` declares its observation's grid in an accepted form: a GridShape member (static
/// constexpr, or a data member) or `GridShape observation_shape() const` (or static).
template <class E>
concept DeclaresGrid = requires(const E& env) {
    { env.observation_shape } -> std::convertible_to<GridShape>;
} || requires(const E& env) {
    { env.observation_shape() } -> std::same_as<GridShape>;
};

/// The grid `env` declares its observation to be, or none when it declares none. Throws
/// std::invalid_argument when the declared grid has an extent below 1 or does not hold
/// exactly observation_size values. A member named `observation_shape` in another form (an
/// std::array, a non-const function) is a compile error, not a grid silently ignored.
template <Environment E>
std::optional<GridShape> grid_shape_of(const E& env) {
    GridShape shape;
    if constexpr (requires { { env.observation_shape } -> std::convertible_to<GridShape>; }) {
        shape = env.observation_shape;
    } else if constexpr (DeclaresGrid<E>) {
        shape = env.observation_shape();
    } else if constexpr (requires { &E::observation_shape; } ||
                         requires(E& e) { e.observation_shape(); }) {
        static_assert(detail::always_false<E>,
                      "maskrl: the environment's observation_shape is in no accepted form: "
                      "declare `static constexpr maskrl::GridShape observation_shape{C, H, W};` "
                      "or `maskrl::GridShape observation_shape() const`");
    } else {
        return std::nullopt;
    }
    if (!shape.valid() || shape.size() != observation_size_of(env))
        throw std::invalid_argument(
            "the environment declares a grid observation_shape of " + shape.describe() + " (" +
            std::to_string(shape.size()) + " values), but its observation_size is " +
            std::to_string(observation_size_of(env)) +
            (shape.valid() ? "" : "; every extent must be at least 1"));
    return shape;
}

/// Whether `E` takes its action as one int (`step(int, obs)`), not one choice per component.
template <class E>
concept StepsWithOneChoice = requires(E& env, int action, std::span<float> obs) {
    { env.step(action, obs) } -> std::same_as<StepResult>;
};

/// The action space of `env` (Discrete(action_count) for a compile-time environment). An
/// environment that steps with one int but declares a space of several components (whose
/// other choices it would never see) throws std::invalid_argument.
template <Environment E>
ActionSpace action_space_of(const E& env) {
    if constexpr (StaticEnvironment<E>) {
        return ActionSpace::discrete(E::action_count);
    } else {
        ActionSpace space = env.action_space();
        if constexpr (StepsWithOneChoice<E>)
            if (space.components() != 1)
                throw std::invalid_argument(
                    "environment: its action space is " + space.describe() + ", " +
                    std::to_string(space.components()) +
                    " choices a step, but its step(int, obs) takes one; take a "
                    "std::span<const int> (one choice per component)");
        return space;
    }
}

/// Applies `action` (one choice per component) to `env`.
template <Environment E>
StepResult step_of(E& env, std::span<const int> action, std::span<float> obs) {
    if constexpr (StepsWithOneChoice<E>)
        return env.step(action[0], obs);
    else
        return env.step(action, obs);
}

/// The environment's mask, or every action allowed if it has none.
template <StaticEnvironment E>
Mask<E::action_count> action_mask_of(const E& env) {
    static_assert(mask_declared_correctly<E>());
    if constexpr (MaskedEnvironment<E>) {
        return detail::call_action_mask(env);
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
        if constexpr (FlatMaskedEnvironment<E>) detail::call_action_mask(env, mask);
    }
}

namespace detail {

// The checks training (VecEnv), evaluation (evaluate) and acting with an environment share, so
// that an environment's mistake is the same error wherever it shows.

/// A quiet NaN with a payload of its own, kept in one slot just past an observation: no
/// observation is written as these bits, so a write of one value past the end changes it.
inline float observation_guard_value() { return std::bit_cast<float>(std::uint32_t{0x7fa5f00d}); }

/// Throws std::out_of_range when `guard` (the slot past an observation of `observation_size`
/// values) was overwritten in `call`, and restores it; `name()` names the environment.
template <class Name>
void check_observation_guard(float& guard, int observation_size, const char* call,
                             long long step, Name&& name) {
    if (std::bit_cast<std::uint32_t>(guard) ==
        std::bit_cast<std::uint32_t>(observation_guard_value()))
        return;
    guard = observation_guard_value();
    throw std::out_of_range(name() + " wrote past its " + std::to_string(observation_size) +
                            "-value observation in " + call + " at episode step " +
                            std::to_string(step));
}

/// Throws NonFiniteError when `reward` or an entry of `observation` is NaN or infinite;
/// `name()` names the environment.
template <class Name>
void check_finite_step(std::span<const float> observation, float reward, long long step,
                       Name&& name) {
    if (!is_finite(reward))
        throw NonFiniteError(name() + " returned a non-finite reward at episode step " +
                             std::to_string(step));
    for (std::size_t k = 0; k < observation.size(); ++k)
        if (!is_finite(observation[k]))
            throw NonFiniteError(name() + " returned a non-finite observation (entry " +
                                 std::to_string(k) + ") at episode step " +
                                 std::to_string(step));
}

}  // namespace detail

}  // namespace maskrl
