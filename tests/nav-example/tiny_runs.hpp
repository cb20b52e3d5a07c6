#pragma once
// Settings of the nav example's tests: a training run of a few seconds, a quiet evaluation.

#include <cstdint>

#include "evaluate.hpp"
#include "settings.hpp"

namespace nav_example {

/// A quiet evaluation of one map per set from `seed`.
inline NavEvaluateOptions one_map_per_set(std::uint64_t seed) {
    NavEvaluateOptions o;
    o.seed = seed;
    o.episodes_per_set = 1;
    o.progress_seconds = 0;
    return o;
}

/// Two copies, one epoch of 64-sample updates, 16-unit networks, two 256-step stages.
inline TrainSettings tiny_settings() {
    TrainSettings s = quick_preset();
    s.ppo.n_envs = 2;
    s.ppo.n_steps = 64;
    s.ppo.batch_size = 64;
    s.ppo.n_epochs = 1;
    s.ppo.network = {{16}, {16}, maskrl::Activation::tanh};
    s.curriculum = {{{MapKind::corridor, 2, 2, 2}, 256}, {{MapKind::random, 5, 3, 5}, 256}};
    return s;
}

}  // namespace nav_example
