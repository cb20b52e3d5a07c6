// How one training iteration's time grows with network width, the number of environment
// copies and the steps per iteration. Each case holds several benchmarks named
// scale/<what>/<value>; `maskrl-bench 'scale/width'` runs one series.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <catch2/catch.hpp>
#include <maskrl/envs/nav/learner.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/maskrl.hpp>

#include "bench_threads.hpp"
#include <string>

using namespace maskrl;
using namespace maskrl::envs::nav;

namespace {

int threads_for(int width) {
    // the team pays from a few hundred units (docs/BENCHMARKS.md)
    return width >= 256 ? bench_threads() : 1;
}

void bench_iteration(const std::string& name, PpoConfig c) {
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::advanced});
    Ppo<NavEnv> trainer(env, c, 6);
    BENCHMARK(name.c_str()) { return trainer.iterate().total_steps; };
}

}  // namespace

TEST_CASE("scale/width") {
    // the paper's settings (1 copy, 2048 steps, minibatch 64, 10 epochs), two hidden layers
    for (int width : {64, 128, 256, 512, 1024}) {
        PpoConfig c = maskrl::envs::nav::paper_learner(training_curriculum_steps);
        c.network = {{width, width}, {width, width}, Activation::relu};
        c.learner_threads = threads_for(width);
        bench_iteration("scale/width/" + std::to_string(width), c);
    }
}

TEST_CASE("scale/n_envs") {
    // [64, 64] networks, 2048 steps per iteration split over the copies, minibatch 64
    for (int n_envs : {1, 4, 16, 64}) {
        PpoConfig c = maskrl::envs::nav::paper_learner(training_curriculum_steps);
        c.network = {{64, 64}, {64, 64}, Activation::relu};
        c.n_envs = n_envs;
        c.n_steps = 2048 / n_envs;
        c.env_threads = n_envs >= 16 ? 2 : 1;
        bench_iteration("scale/n_envs/" + std::to_string(n_envs), c);
    }
}

TEST_CASE("scale/steps") {
    // [64, 64] networks, one copy, steps per iteration (the update grows with them too)
    for (int steps : {512, 2048, 8192}) {
        PpoConfig c = maskrl::envs::nav::paper_learner(training_curriculum_steps);
        c.network = {{64, 64}, {64, 64}, Activation::relu};
        c.n_steps = steps;
        bench_iteration("scale/steps/" + std::to_string(steps), c);
    }
}
