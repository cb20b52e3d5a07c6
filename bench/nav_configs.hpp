#pragma once
// Settings and environments the navigation benchmarks share (bench-ppo.cpp, bench-recurrent.cpp).
#include <maskrl/envs/nav/learner.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/policy.hpp>
#include <maskrl/ppo_config.hpp>

#include "bench_threads.hpp"

/// The paper's PPO settings (one copy, 2 048 steps, minibatch 64, 10 epochs): its networks on
/// every core, or [64, 64] ReLU networks on one thread.
inline maskrl::PpoConfig update_config(bool paper_networks) {
    namespace nav = maskrl::envs::nav;
    maskrl::PpoConfig c = nav::paper_learner(nav::training_curriculum_steps);
    if (!paper_networks) c.network = {{64, 64}, {64, 64}, maskrl::Activation::relu};
    c.learner_threads = paper_networks ? bench_threads() : 1;
    return c;
}

/// The quick preset of maskrl-nav (examples/nav/settings.hpp) with `network`, restated here so
/// the benchmarks need no JSON or CLI dependency.
inline maskrl::PpoConfig quick_preset_config(maskrl::NetworkConfig network) {
    maskrl::PpoConfig c;
    c.n_envs = 16;
    c.n_steps = 512;
    c.batch_size = 1024;
    c.n_epochs = 4;
    c.gamma = 0.999f;
    c.ent_coef = 0.001f;
    c.network = std::move(network);
    return c;
}

/// The curriculum's hardest stage (25 obstacles) with `mask`.
inline maskrl::envs::nav::NavEnv hardest_stage(
    maskrl::envs::nav::MaskKind mask = maskrl::envs::nav::MaskKind::advanced) {
    using namespace maskrl::envs::nav;
    return NavEnv({.difficulty = training_curriculum[5].difficulty, .mask = mask});
}
