#pragma once
/// \file
/// LavaGrid: a small grid world where masking decides the outcome. The agent walks from the
/// top-left corner to the goal in the bottom-right along a winding safe path; stepping on lava
/// ends the episode with reward -1. The mask forbids moves into lava and off the grid, so a
/// masked agent can only fail by running out of time. Used by the demo and the tests.

#include <array>
#include <span>
#include <string_view>

#include "maskrl/environment.hpp"
#include "maskrl/mask.hpp"

namespace maskrl::envs {

/// A 7 x 7 grid with a lava maze; actions up, down, left, right.
class LavaGrid {
public:
    static constexpr int width = 7, height = 7;
    static constexpr int observation_size = width * height;  ///< one-hot agent position
    static constexpr int action_count = 4;                   ///< up, down, left, right
    static constexpr int step_limit = 60;

    /// `masked`: whether action_mask() forbids lava and walls (else everything is allowed).
    explicit LavaGrid(bool masked = true) : masked_(masked) {}

    void reset(std::uint64_t /*seed*/, std::span<float> obs) {
        x_ = 0;
        y_ = 0;
        steps_ = 0;
        reached_ = false;
        write(obs);
    }

    StepResult step(int action, std::span<float> obs) {
        const auto [nx, ny] = target_of(action);
        ++steps_;
        StepResult r{-0.01f, false, false};
        if (inside(nx, ny)) {
            x_ = nx;
            y_ = ny;
        }
        if (cell(x_, y_) == 'L') {
            r = {-1.0f, true, false};
        } else if (cell(x_, y_) == 'G') {
            r = {1.0f, true, false};
            reached_ = true;
        } else if (steps_ >= step_limit) {
            r.truncated = true;
        }
        write(obs);
        return r;
    }

    /// Moves that stay on the grid and off lava.
    Mask<action_count> action_mask() const {
        Mask<action_count> mask;
        if (!masked_) return mask;
        for (int a = 0; a < action_count; ++a) {
            const auto [nx, ny] = target_of(a);
            mask.set(a, inside(nx, ny) && cell(nx, ny) != 'L');
        }
        return mask;
    }

    /// Whether the last episode reached the goal.
    bool success() const { return reached_; }

private:
    static constexpr std::array<std::string_view, height> map_ = {
        ".LLLLLL",  //
        "...LLLL",  //
        "LL..LLL",  //
        "LLL..LL",  //
        "LLLL..L",  //
        "LLLLL..",  //
        "LLLLLLG",  //
    };
    static char cell(int x, int y) { return map_[y][x]; }
    static bool inside(int x, int y) { return x >= 0 && x < width && y >= 0 && y < height; }
    std::pair<int, int> target_of(int action) const {
        constexpr int dx[] = {0, 0, -1, 1}, dy[] = {-1, 1, 0, 0};
        return {x_ + dx[action], y_ + dy[action]};
    }
    void write(std::span<float> obs) const {
        for (auto& v : obs) v = 0.0f;
        obs[y_ * width + x_] = 1.0f;
    }

    bool masked_;
    int x_ = 0, y_ = 0, steps_ = 0;
    bool reached_ = false;
};

}  // namespace maskrl::envs
