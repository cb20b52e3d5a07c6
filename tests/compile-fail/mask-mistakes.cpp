// Compile-fail cases (ctest `compile-fail/*`): each MISTAKE is a mask declared almost right,
// which maskrl must refuse at compile time with a message naming the accepted forms for the
// environment's kind rather than train without the mask. MISTAKE 0 and the cases from 100 on
// are correct declarations and compile. Cases from 20 on are run-time environments (sizes
// known when built, RUNTIME defined).
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#if defined(THROUGH_VEC_ENV)
#include <maskrl/vec_env.hpp>
#else
#include <maskrl/environment.hpp>  // without Eigen: each case checks in a fraction of a second
#endif

#if MISTAKE < 20 || (MISTAKE >= 100 && MISTAKE < 120)
struct Corridor {
    static constexpr int observation_size = 1;
    static constexpr int action_count = 4;
    int x = 0;
    void reset(std::uint64_t, std::span<float> obs) { obs[0] = 0.0f; }
    maskrl::StepResult step(int, std::span<float> obs) {
        obs[0] = static_cast<float>(++x);
        return {};
    }
#if MISTAKE == 0
    maskrl::Mask<4> action_mask() const { return maskrl::Mask<4>::only({1, 2}); }
#elif MISTAKE == 1  // sb3-contrib's name
    maskrl::Mask<4> action_masks() const { return maskrl::Mask<4>::only({1, 2}); }
#elif MISTAKE == 2  // not const
    maskrl::Mask<4> action_mask() { return maskrl::Mask<4>::only({1, 2}); }
#elif MISTAKE == 3  // an array of bools
    std::array<bool, 4> action_mask() const { return {false, true, true, false}; }
#elif MISTAKE == 4  // a vector of bools
    std::vector<bool> action_mask() const { return {false, true, true, false}; }
#elif MISTAKE == 5  // a mask of another size
    maskrl::Mask<5> action_mask() const { return maskrl::Mask<5>::only({1, 2}); }
#elif MISTAKE == 6  // another common name
    maskrl::Mask<4> get_action_mask() const { return maskrl::Mask<4>::only({1, 2}); }
#elif MISTAKE == 7  // says it has a mask, has none
    static constexpr bool has_action_mask = true;
#elif MISTAKE == 8  // an overload set of per-action queries
    bool action_mask(int a) const { return a == 1; }
    bool action_mask(std::size_t a) const { return a == 1; }
#elif MISTAKE == 9  // a member template
    template <class I>
    bool action_mask(I a) const { return a == 1; }
#elif MISTAKE == 10  // a per-action query: the mistake is the parameter
    bool action_mask(int a) const { return a == 1; }
#elif MISTAKE == 11  // a data member
    maskrl::Mask<4> action_mask = maskrl::Mask<4>::only({1, 2});
#elif MISTAKE == 12  // a misspelt name in an environment that says it has a mask
    static constexpr bool has_action_mask = true;
    maskrl::Mask<4> action_maks() const { return maskrl::Mask<4>::only({1, 2}); }
#elif MISTAKE == 13  // the accepted form and a non-const twin
    maskrl::Mask<4> action_mask() const { return maskrl::Mask<4>::only({1, 2}); }
    maskrl::Mask<4> action_mask() { return maskrl::Mask<4>::all(); }
#elif MISTAKE == 100  // says it has none: an action_masks() for other uses is then fine
    static constexpr bool has_action_mask = false;
    std::vector<bool> action_masks() const { return {true, true, true, true}; }
#elif MISTAKE == 101  // a cached mask returned by reference
    maskrl::Mask<4> cached = maskrl::Mask<4>::only({1, 2});
    const maskrl::Mask<4>& action_mask() const { return cached; }
#elif MISTAKE == 102  // noexcept
    maskrl::Mask<4> action_mask() const noexcept { return maskrl::Mask<4>::only({1, 2}); }
#endif
};
#if MISTAKE == 14  // a free function
maskrl::Mask<4> action_mask(const Corridor&) { return maskrl::Mask<4>::only({1, 2}); }
#endif
#if MISTAKE == 103  // inherited from a base class
struct CorridorBase {
    maskrl::Mask<4> action_mask() const { return maskrl::Mask<4>::only({1, 2}); }
};
struct Inherited : Corridor, CorridorBase {};
using Env = Inherited;
#else
using Env = Corridor;
#endif
#else
// A run-time environment: MultiDiscrete([2, 3]).
struct Units {
    void reset(std::uint64_t, std::span<float> obs) { obs[0] = 0.0f; }
    int observation_size() const { return 1; }
    maskrl::ActionSpace action_space() const { return maskrl::ActionSpace::multi_discrete({2, 3}); }
    maskrl::StepResult step(std::span<const int>, std::span<float> obs) {
        obs[0] = 1.0f;
        return {};
    }
#if MISTAKE == 20  // the overloads of issue 32: neither is an accepted form
    void action_mask(std::span<bool> mask, int) const { mask[0] = false; }
    void action_mask(std::vector<bool>& mask) const { mask[0] = false; }
#elif MISTAKE == 21  // sb3-contrib's name, run-time sizes: the run-time forms are named
    void action_masks(std::span<bool> mask) const { mask[0] = false; }
#elif MISTAKE == 22  // not const
    void action_mask(std::span<bool> mask) { mask[0] = false; }
#elif MISTAKE == 23  // the compile-time form in a run-time environment
    maskrl::Mask<5> action_mask() const { return maskrl::Mask<5>::only({1, 2, 3}); }
#elif MISTAKE == 24  // a member template
    template <class M>
    void action_mask(M& mask) const { mask[0] = false; }
#elif MISTAKE == 25  // returns something
    bool action_mask(std::span<bool> mask) const { return mask[0] = false; }
#elif MISTAKE == 26  // conditional, with the component as size_t
    void action_mask(std::span<const int>, std::size_t, std::span<bool> mask) const {
        mask[0] = false;
    }
#elif MISTAKE == 27  // says it has a mask, misspelt
    static constexpr bool has_action_mask = true;
    void actionMask(std::span<bool> mask) const { mask[0] = false; }
#elif MISTAKE == 28  // the accepted flat form and another arity
    void action_mask(std::span<bool> mask) const { mask[0] = false; }
    void action_mask(std::span<bool> mask, int) const { mask[0] = false; }
#elif MISTAKE == 120  // the flat form
    void action_mask(std::span<bool> mask) const { mask[0] = false; }
#elif MISTAKE == 121  // the conditional form
    void action_mask(std::span<const int>, int c, std::span<bool> mask) const {
        if (c == 1) mask[0] = false;
    }
#endif
};
#if MISTAKE == 29  // a free function
void action_mask(const Units&, std::span<bool> mask) { mask[0] = false; }
#endif
using Env = Units;
#endif

// What VecEnv, Ppo, evaluate and the policy's act functions assert; THROUGH_VEC_ENV checks
// that a user meets it there.
static_assert(maskrl::mask_declared_correctly<Env>());

int main() {
#if defined(THROUGH_VEC_ENV)
    maskrl::VecEnv<Env> envs(std::vector<Env>(2), 1);
    envs.reset();
    return envs.masks()(0, 0) ? 0 : 1;
#endif
}
