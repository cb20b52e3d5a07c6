#pragma once
/// \file
/// Action masks: a fixed-size set of allowed actions, and mask functions that compose.
///
/// A mask says which discrete actions are allowed (`true` = allowed). A *mask function* is any
/// callable `f(const Env&) -> Mask<N>`; `mask_and`, `mask_or` and `mask_override` build new mask
/// functions from old ones, so a safety mask can be stacked on a task mask without either knowing
/// of the other.

#include <array>
#include <bit>
#include <cstdint>
#include <initializer_list>
#include <span>
#include <stdexcept>
#include <string>

namespace maskrl {

/// The set of allowed actions among `N` (1 to 65 536), stored as bits (one 64-bit word for
/// N up to 64, so the common small masks cost a register).
template <int N>
class Mask {
    static_assert(N >= 1 && N <= 65536, "maskrl::Mask supports 1 to 65536 actions");
    static constexpr int words = (N + 63) / 64;

public:
    /// Number of actions the mask covers.
    static constexpr int size = N;

    /// Every action allowed (the default: an environment without a mask allows everything).
    constexpr Mask() {
        for (auto& w : bits_) w = ~std::uint64_t{0};
        trim();
    }

    /// Every action allowed.
    static constexpr Mask all() { return Mask(); }
    /// No action allowed (useful as the start of an explicit allow list).
    static constexpr Mask none() {
        Mask m;
        for (auto& w : m.bits_) w = 0;
        return m;
    }
    /// Only the listed actions allowed; an action outside [0, N) throws std::out_of_range.
    static constexpr Mask only(std::initializer_list<int> actions) {
        Mask m = none();
        for (int a : actions) m.allow(a);
        return m;
    }
    /// From raw bits (bit a = action a); bits at or beyond N are dropped. (N up to 64.)
    static constexpr Mask from_bits(std::uint64_t bits)
        requires(N <= 64)
    {
        Mask m;
        m.bits_[0] = bits;
        m.trim();
        return m;
    }

    /// Whether action `a` is allowed. Here and below, an action outside [0, N) throws
    /// std::out_of_range.
    constexpr bool allowed(int a) const {
        checked(a);
        return (bits_[a / 64] >> (a % 64)) & 1u;
    }
    constexpr bool operator[](int a) const { return allowed(a); }
    /// Allows action `a`.
    constexpr void allow(int a) {
        checked(a);
        bits_[a / 64] |= bit(a);
    }
    /// Forbids action `a`.
    constexpr void forbid(int a) {
        checked(a);
        bits_[a / 64] &= ~bit(a);
    }
    /// Sets whether action `a` is allowed.
    constexpr void set(int a, bool is_allowed) { is_allowed ? allow(a) : forbid(a); }

    /// Number of allowed actions.
    constexpr int count() const {
        int n = 0;
        for (auto w : bits_) n += std::popcount(w);
        return n;
    }
    /// Whether at least one action is allowed.
    constexpr bool any() const {
        for (auto w : bits_)
            if (w != 0) return true;
        return false;
    }
    /// Raw bits (bit a = action a). (N up to 64.)
    constexpr std::uint64_t bits() const
        requires(N <= 64)
    {
        return bits_[0];
    }

    /// Allowed by both.
    friend constexpr Mask operator&(Mask a, Mask b) {
        for (int w = 0; w < words; ++w) a.bits_[w] &= b.bits_[w];
        return a;
    }
    /// Allowed by either.
    friend constexpr Mask operator|(Mask a, Mask b) {
        for (int w = 0; w < words; ++w) a.bits_[w] |= b.bits_[w];
        return a;
    }
    /// Allowed exactly where this one forbids.
    constexpr Mask operator~() const {
        Mask m = *this;
        for (auto& w : m.bits_) w = ~w;
        m.trim();
        return m;
    }
    constexpr bool operator==(const Mask&) const = default;

private:
    // clears the bits at or beyond N in the last word
    constexpr void trim() {
        if constexpr (N % 64 != 0) bits_[words - 1] &= (std::uint64_t{1} << (N % 64)) - 1;
    }
    static constexpr std::uint64_t bit(int a) { return std::uint64_t{1} << (a % 64); }
    static constexpr int checked(int a) {
        if (a < 0 || a >= N)
            throw std::out_of_range("maskrl::Mask<" + std::to_string(N) + ">: action " +
                                    std::to_string(a) + " is outside [0, " +
                                    std::to_string(N) + ")");
        return a;
    }

    std::array<std::uint64_t, words> bits_{};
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

/// Thrown when a state allows no action at all (or, in a space of several components, no
/// choice of one component): the policy would have nothing to choose from. Training and
/// evaluation name the environment copy and the episode step; inference names the call.
class AllMaskedError : public std::runtime_error {
public:
    AllMaskedError(int env_index, long long step, int component = -1)
        : std::runtime_error(what_is_masked(component) + " is masked in environment " +
                             std::to_string(env_index) + " at step " + std::to_string(step) +
                             ": a mask must leave at least one action allowed"),
          env_index_(env_index),
          step_(step),
          component_(component) {}
    /// A mask given to an inference call (`where`, e.g. "ActorCritic::act_greedy"), which has
    /// no environment copy or step (both -1).
    AllMaskedError(const std::string& where, int component)
        : std::runtime_error(what_is_masked(component) + " is masked in the mask given to " +
                             where + ": a mask must leave at least one action allowed"),
          env_index_(-1),
          step_(-1),
          component_(component) {}
    /// An evaluation's episode `episode` (counted from 0) whose step `step` allowed nothing;
    /// env_index() is 0, evaluation's one environment.
    static AllMaskedError in_evaluation(int episode, long long step, int component = -1) {
        return AllMaskedError(what_is_masked(component) + " is masked in evaluation episode " +
                                  std::to_string(episode) + " at step " + std::to_string(step) +
                                  ": a mask must leave at least one action allowed",
                              0, step, component);
    }
    /// Index of the environment copy that produced the empty mask (-1: an inference call).
    int env_index() const { return env_index_; }
    /// Step (counted from the start of the episode) at which it happened (-1: inference).
    long long step() const { return step_; }
    /// The component whose choices were all masked (-1: the whole action).
    int component() const { return component_; }

private:
    AllMaskedError(const std::string& message, int env_index, long long step, int component)
        : std::runtime_error(message),
          env_index_(env_index),
          step_(step),
          component_(component) {}

    static std::string what_is_masked(int component) {
        return "every " + (component >= 0 ? "choice of component " + std::to_string(component)
                                          : std::string("action"));
    }

    int env_index_;
    long long step_;
    int component_;
};

/// A mask whose size is known at run time, for the inference calls and for environments that
/// build a flat mask themselves: a contiguous array of bool (true = allowed) that converts to
/// `std::span<bool>` and `std::span<const bool>`, which `std::vector<bool>` (packed bits)
/// cannot.
class MaskBuffer {
public:
    MaskBuffer() = default;
    /// `size` entries, each `allowed`.
    explicit MaskBuffer(std::size_t size, bool allowed = true)
        : data_(size ? new bool[size] : nullptr), size_(size) {
        fill(allowed);
    }
    MaskBuffer(const MaskBuffer& o) : MaskBuffer(o.size_) {
        for (std::size_t i = 0; i < size_; ++i) data_[i] = o.data_[i];
    }
    MaskBuffer(MaskBuffer&& o) noexcept : data_(o.data_), size_(o.size_) {
        o.data_ = nullptr;
        o.size_ = 0;
    }
    MaskBuffer& operator=(MaskBuffer o) noexcept {
        bool* d = o.data_;
        o.data_ = data_;
        data_ = d;
        const std::size_t n = o.size_;
        o.size_ = size_;
        size_ = n;
        return *this;
    }
    // An owning array by hand: <memory> alone would triple this header's compile time.
    ~MaskBuffer() { delete[] data_; }

    /// Sets every entry.
    void fill(bool allowed) {
        for (std::size_t i = 0; i < size_; ++i) data_[i] = allowed;
    }
    std::size_t size() const { return size_; }
    bool* data() { return data_; }
    const bool* data() const { return data_; }
    bool* begin() { return data_; }
    bool* end() { return data_ + size_; }
    const bool* begin() const { return data_; }
    const bool* end() const { return data_ + size_; }
    /// Entry i (unchecked, as a span's).
    bool& operator[](std::size_t i) { return data_[i]; }
    bool operator[](std::size_t i) const { return data_[i]; }
    operator std::span<bool>() { return {data_, size_}; }
    operator std::span<const bool>() const { return {data_, size_}; }

private:
    bool* data_ = nullptr;
    std::size_t size_ = 0;
};

/// Throws AllMaskedError if `mask` allows nothing.
template <int N>
void require_any_allowed(Mask<N> mask, int env_index, long long step) {
    if (!mask.any()) throw AllMaskedError(env_index, step);
}

}  // namespace maskrl
