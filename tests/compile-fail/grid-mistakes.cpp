// Compile-fail cases (ctest `compile-fail/grid-*`): a grid observation declared almost right
// must stop compilation with a message naming the accepted forms, not leave the environment
// without a grid (and a conv policy refused at run time for a reason the author cannot see).
// MISTAKE 0 to 2 are correct declarations and compile.
#include <array>
#include <cstdint>
#include <span>

#include <maskrl/environment.hpp>  // without Eigen: each case checks in a fraction of a second

struct Board {
    static constexpr int observation_size = 12;
    static constexpr int action_count = 4;
#if MISTAKE == 0
    static constexpr maskrl::GridShape observation_shape{3, 2, 2};
#elif MISTAKE == 1
    maskrl::GridShape observation_shape() const { return {3, 2, 2}; }
#elif MISTAKE == 2
    static maskrl::GridShape observation_shape() { return {3, 2, 2}; }
#elif MISTAKE == 10  // an array of the three extents
    static constexpr std::array<int, 3> observation_shape{3, 2, 2};
#elif MISTAKE == 11  // not const
    maskrl::GridShape observation_shape() { return {3, 2, 2}; }
#elif MISTAKE == 12  // another return type
    std::array<int, 3> observation_shape() const { return {3, 2, 2}; }
#endif
    void reset(std::uint64_t, std::span<float>) {}
    maskrl::StepResult step(int, std::span<float>) { return {}; }
};

int main() { return maskrl::grid_shape_of(Board{})->channels == 3 ? 0 : 1; }
