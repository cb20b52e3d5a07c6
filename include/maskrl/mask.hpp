#pragma once
/// \file
/// Action masks: a fixed-size set of allowed actions, and mask functions that compose.
///
/// A mask says which discrete actions are allowed (`true` = allowed). A *mask function* is any
/// callable `f(const Env&) -> Mask<N>`; `mask_and`, `mask_or` and `mask_override` build new mask
/// functions from old ones, so a safety mask can be stacked on a task mask without either knowing
/// of the other.

#include <bit>
#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>

namespace maskrl {

/// The set of allowed actions among `N` (at most 64), stored as bits.
template <int N>
class Mask {
    static_assert(N >= 1 && N <= 64, "maskrl::Mask supports 1 to 64 actions");

public:
    /// Number of actions the mask covers.
    static constexpr int size = N;

    /// Every action allowed (the default: an environment without a mask allows everything).
    constexpr Mask() : bits_(full_bits()) {}

    /// Every action allowed.
    static constexpr Mask all() { return Mask(); }
    /// No action allowed (useful as the start of an explicit allow list).
    static constexpr Mask none() { return from_bits(0); }
    /// Only the listed actions allowed; an action outside [0, N) throws std::out_of_range.
    static constexpr Mask only(std::initializer_list<int> actions) {
        Mask m = none();
        for (int a : actions) m.allow(a);
        return m;
    }
    /// From raw bits (bit a = action a); bits at or beyond N are dropped.
    static constexpr Mask from_bits(std::uint64_t bits) {
        Mask m;
        m.bits_ = bits & full_bits();
        return m;
    }

    /// Whether action `a` is allowed. Here and below, an action outside [0, N) throws
    /// std::out_of_range.
    constexpr bool allowed(int a) const { return (bits_ >> checked(a)) & 1u; }
    constexpr bool operator[](int a) const { return allowed(a); }
    /// Allows action `a`.
    constexpr void allow(int a) { bits_ |= bit(checked(a)); }
    /// Forbids action `a`.
    constexpr void forbid(int a) { bits_ &= ~bit(checked(a)); }
    /// Sets whether action `a` is allowed.
    constexpr void set(int a, bool is_allowed) { is_allowed ? allow(a) : forbid(a); }

    /// Number of allowed actions.
    constexpr int count() const { return std::popcount(bits_); }
    /// Whether at least one action is allowed.
    constexpr bool any() const { return bits_ != 0; }
    /// Raw bits (bit a = action a).
    constexpr std::uint64_t bits() const { return bits_; }

    /// Allowed by both.
    friend constexpr Mask operator&(Mask a, Mask b) { return from_bits(a.bits_ & b.bits_); }
    /// Allowed by either.
    friend constexpr Mask operator|(Mask a, Mask b) { return from_bits(a.bits_ | b.bits_); }
    /// Allowed exactly where this one forbids.
    constexpr Mask operator~() const { return from_bits(~bits_); }
    constexpr bool operator==(const Mask&) const = default;

private:
    static constexpr std::uint64_t full_bits() {
        return N == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << N) - 1;
    }
    static constexpr std::uint64_t bit(int a) { return std::uint64_t{1} << a; }
    static constexpr int checked(int a) {
        if (a < 0 || a >= N)
            throw std::out_of_range("maskrl::Mask<" + std::to_string(N) + ">: action " +
                                    std::to_string(a) + " is outside [0, " +
                                    std::to_string(N) + ")");
        return a;
    }

    std::uint64_t bits_;
};

/// A partial decision about some actions: where `decided` is set, the action's fate is `value`;
/// elsewhere the decision has no opinion. Used by `mask_override`.
template <int N>
struct MaskDecision {
    Mask<N> decided = Mask<N>::none();  ///< actions this decision speaks about
    Mask<N> value = Mask<N>::none();    ///< for those actions: allowed (1) or forbidden (0)

    /// Forces action `a` to be allowed.
    constexpr void allow(int a) {
        decided.allow(a);
        value.allow(a);
    }
    /// Forces action `a` to be forbidden.
    constexpr void forbid(int a) {
        decided.allow(a);
        value.forbid(a);
    }
};

/// `base` where `decision` has no opinion, `decision.value` where it has.
template <int N>
constexpr Mask<N> apply_decision(Mask<N> base, MaskDecision<N> decision) {
    return (base & ~decision.decided) | (decision.value & decision.decided);
}

/// A mask function allowing only what both `f` and `g` allow.
template <class F, class G>
constexpr auto mask_and(F f, G g) {
    return [f, g](const auto& env) { return f(env) & g(env); };
}

/// A mask function allowing what either `f` or `g` allows.
template <class F, class G>
constexpr auto mask_or(F f, G g) {
    return [f, g](const auto& env) { return f(env) | g(env); };
}

/// A mask function that takes `base`'s mask and lets `overrider` (returning a MaskDecision) force
/// individual actions allowed or forbidden on top of it.
template <class F, class G>
constexpr auto mask_override(F base, G overrider) {
    return [base, overrider](const auto& env) { return apply_decision(base(env), overrider(env)); };
}

/// Thrown when a state allows no action at all: the policy would have nothing to choose from.
class AllMaskedError : public std::runtime_error {
public:
    AllMaskedError(int env_index, long long step)
        : std::runtime_error("every action is masked in environment " + std::to_string(env_index) +
                             " at step " + std::to_string(step) +
                             ": a mask must leave at least one action allowed"),
          env_index_(env_index),
          step_(step) {}
    /// Index of the environment copy that produced the empty mask.
    int env_index() const { return env_index_; }
    /// Step (counted from the start of the episode) at which it happened.
    long long step() const { return step_; }

private:
    int env_index_;
    long long step_;
};

/// Throws AllMaskedError if `mask` allows nothing.
template <int N>
void require_any_allowed(Mask<N> mask, int env_index, long long step) {
    if (!mask.any()) throw AllMaskedError(env_index, step);
}

}  // namespace maskrl
