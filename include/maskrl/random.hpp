#pragma once
/// \file
/// A small, portable pseudo-random generator. The standard library's distributions are
/// implementation-defined, so results would differ between libstdc++ and libc++; everything in
/// maskrl draws from this generator so that a seed gives the same numbers on every build.

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

namespace maskrl {

/// xoshiro256** seeded through splitmix64: fast, 256-bit state, good statistical quality.
class Rng {
public:
    using result_type = std::uint64_t;

    /// Seeds the four state words from one 64-bit seed via splitmix64.
    explicit Rng(std::uint64_t seed = 0) { this->seed(seed); }

    /// Re-seeds the generator; the same seed always gives the same stream.
    void seed(std::uint64_t seed) {
        std::uint64_t x = seed;
        for (auto& word : state_) word = splitmix64(x);
        has_spare_normal_ = false;
    }

    static constexpr result_type min() { return 0; }
    static constexpr result_type max() { return std::numeric_limits<result_type>::max(); }

    /// The next 64 random bits.
    result_type operator()() {
        const std::uint64_t result = rotl(state_[1] * 5, 7) * 9;
        const std::uint64_t t = state_[1] << 17;
        state_[2] ^= state_[0];
        state_[3] ^= state_[1];
        state_[1] ^= state_[2];
        state_[0] ^= state_[3];
        state_[2] ^= t;
        state_[3] = rotl(state_[3], 45);
        return result;
    }

    /// Uniform double in [0, 1) with 53 random bits.
    double uniform() { return static_cast<double>((*this)() >> 11) * 0x1.0p-53; }

    /// Uniform double in [lo, hi).
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

    /// Uniform integer in [0, n), unbiased (Lemire's multiply-and-reject). n must be > 0.
    std::uint64_t below(std::uint64_t n) {
        __uint128_t m = static_cast<__uint128_t>((*this)()) * n;
        auto low = static_cast<std::uint64_t>(m);
        if (low < n) {
            const std::uint64_t threshold = (0 - n) % n;
            while (low < threshold) {
                m = static_cast<__uint128_t>((*this)()) * n;
                low = static_cast<std::uint64_t>(m);
            }
        }
        return static_cast<std::uint64_t>(m >> 64);
    }

    /// Uniform integer in [lo, hi] (both inclusive); requires lo <= hi.
    int between(int lo, int hi) {
        return lo + static_cast<int>(below(static_cast<std::uint64_t>(hi - lo) + 1));
    }

    /// Standard normal deviate (Marsaglia's polar method; one spare kept for the next call).
    double normal() {
        if (has_spare_normal_) {
            has_spare_normal_ = false;
            return spare_normal_;
        }
        double u = 0.0, v = 0.0, s = 0.0;
        do {
            u = 2.0 * uniform() - 1.0;
            v = 2.0 * uniform() - 1.0;
            s = u * u + v * v;
        } while (s >= 1.0 || s == 0.0);
        const double factor = std::sqrt(-2.0 * std::log(s) / s);
        spare_normal_ = v * factor;
        has_spare_normal_ = true;
        return u * factor;
    }

    /// A fresh 64-bit seed for a child generator (e.g. one per environment copy).
    std::uint64_t split() { return (*this)() ^ 0x9e3779b97f4a7c15ULL; }

    /// The full generator state, for checkpoints: four state words, the spare-normal flag and
    /// the spare value's bits.
    struct State {
        std::array<std::uint64_t, 4> words{};
        std::uint64_t has_spare = 0;
        double spare = 0.0;
        bool operator==(const State&) const = default;
    };
    State state() const { return {state_, has_spare_normal_ ? 1u : 0u, spare_normal_}; }
    /// Takes a state state() returned; throws std::invalid_argument for the all-zero words,
    /// which xoshiro256** never reaches and never leaves (every draw would be 0, and below()
    /// would never return).
    void set_state(const State& s) {
        if ((s.words[0] | s.words[1] | s.words[2] | s.words[3]) == 0)
            throw std::invalid_argument("Rng::set_state: the all-zero state, which no generator "
                                        "reaches");
        state_ = s.words;
        has_spare_normal_ = s.has_spare != 0;
        spare_normal_ = s.spare;
    }

private:
    static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
    static std::uint64_t splitmix64(std::uint64_t& x) {
        std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        return z ^ (z >> 31);
    }

    std::array<std::uint64_t, 4> state_{};
    bool has_spare_normal_ = false;
    double spare_normal_ = 0.0;
};

}  // namespace maskrl
