// Compile-fail cases (ctest `compile-fail/*`): each MISTAKE is a mask declared almost right,
// which maskrl must refuse at compile time with a message naming the expected signature
// rather than train without the mask. MISTAKE 0 is the correct declaration and compiles.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <maskrl/vec_env.hpp>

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
#elif MISTAKE == 8  // says it has none: an action_masks() for other uses is then fine
    static constexpr bool has_action_mask = false;
    std::vector<bool> action_masks() const { return {true, true, true, true}; }
#endif
};

int main() {
    maskrl::VecEnv<Corridor> envs(std::vector<Corridor>(2), 1);
    envs.reset();
    return envs.masks()(0, 0) ? 0 : 1;
}
