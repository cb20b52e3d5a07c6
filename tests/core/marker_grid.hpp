#pragma once
// A one-step grid task for conv policies: a 5 x 5 board shows a marker in one cell (plane 0)
// and which cells may be chosen (plane 1, the same as the mask); the agent picks a cell and
// earns 1 when it picks the marker. Some other cells are allowed too (each with probability
// 1/2), so a policy that ignores plane 0 wins only about one step in 13.
#include <cstdint>
#include <span>

#include "maskrl/environment.hpp"
#include "maskrl/grid_shape.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/random.hpp"

namespace maskrl::testing {

struct MarkerGrid {
    static constexpr int side = 5;
    static constexpr int cells = side * side;
    static constexpr GridShape observation_shape{2, side, side};  // marker, allowed
    static constexpr int observation_size = 2 * cells;
    static constexpr int action_count = cells;

    void reset(std::uint64_t seed, std::span<float> obs) {
        Rng rng(seed);
        marker_ = static_cast<int>(rng.below(cells));
        allowed_ = Mask<cells>::none();
        for (int c = 0; c < cells; ++c)
            if (c == marker_ || rng.uniform() < 0.5) allowed_.allow(c);
        for (int c = 0; c < cells; ++c) {
            obs[static_cast<std::size_t>(c)] = c == marker_ ? 1.0f : 0.0f;
            obs[static_cast<std::size_t>(cells + c)] = allowed_.allowed(c) ? 1.0f : 0.0f;
        }
    }
    StepResult step(int action, std::span<float> obs) {
        hit_ = action == marker_;
        for (float& v : obs) v = 0.0f;
        return {hit_ ? 1.0f : 0.0f, true, false};
    }
    Mask<cells> action_mask() const { return allowed_; }
    bool success() const { return hit_; }

    int marker_ = 0;
    Mask<cells> allowed_ = Mask<cells>::all();
    bool hit_ = false;
};

}  // namespace maskrl::testing
