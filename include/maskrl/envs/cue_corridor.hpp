#pragma once
/// \file
/// CueCorridor: a task that needs memory, with masks in it. At the first step the observation
/// shows a cue (left or right, drawn per episode); then the robot walks a corridor of `length`
/// cells, where the mask allows only "forward" (the walls forbid turning), and reaches a fork,
/// where the mask forbids "forward" and the turn matching the cue pays +1, the other -1. After
/// the first step the observation holds only the position, so a policy without memory can do
/// no better than chance at the fork (about 50 % success); one that remembers the cue can reach
/// 100 %.

#include <cstdint>
#include <span>

#include "maskrl/environment.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/random.hpp"

namespace maskrl::envs {

class CueCorridor {
  public:
    /// cue left, cue right (both 0 after the first step), at the fork, position / length
    static constexpr int observation_size = 4;
    static constexpr int action_count = 3;  ///< left, right, forward
    static constexpr int left = 0, right = 1, forward = 2;

    explicit CueCorridor(int length = 8) : length_(length < 1 ? 1 : length) {}

    void reset(std::uint64_t seed, std::span<float> obs) {
        rng_.seed(seed);
        cue_ = static_cast<int>(rng_.below(2));
        position_ = 0;
        success_ = false;
        write(obs, true);
    }

    StepResult step(int action, std::span<float> obs) {
        if (position_ < length_) {  // in the corridor: the mask allowed forward only
            ++position_;
            write(obs, false);
            return {0.0f, false, false};
        }
        success_ = action == cue_;  // at the fork
        write(obs, false);
        return {success_ ? 1.0f : -1.0f, true, false};
    }

    /// Forward only in the corridor; the two turns only at the fork.
    Mask<action_count> action_mask() const {
        Mask<action_count> mask;
        const bool fork = position_ == length_;
        mask.set(left, fork);
        mask.set(right, fork);
        mask.set(forward, !fork);
        return mask;
    }

    /// Whether the last episode turned the way the cue said.
    bool success() const { return success_; }
    /// The cue of the episode in progress (left or right).
    int cue() const { return cue_; }

  private:
    void write(std::span<float> obs, bool show_cue) const {
        obs[0] = show_cue && cue_ == left ? 1.0f : 0.0f;
        obs[1] = show_cue && cue_ == right ? 1.0f : 0.0f;
        obs[2] = position_ == length_ ? 1.0f : 0.0f;
        obs[3] = static_cast<float>(position_) / static_cast<float>(length_);
    }

    int length_;
    int cue_ = 0, position_ = 0;
    bool success_ = false;
    Rng rng_;
};

}  // namespace maskrl::envs
