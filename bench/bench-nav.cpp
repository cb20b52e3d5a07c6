// Benchmarks of the navigation environment: one step (physics, sonars, touch, reward,
// observation and the selected mask) in the hardest training maps, and one mask evaluation.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <array>
#include <catch2/catch.hpp>
#include <maskrl/envs/nav/nav_env.hpp>

using namespace maskrl;
using namespace maskrl::envs::nav;

namespace {

// A NavEnv on the last curriculum stage (random maps, 25 obstacles) driven by a uniformly
// random allowed action; resets when an episode ends.
class StepDriver {
  public:
    explicit StepDriver(MaskKind kind)
        : env_({.difficulty = training_curriculum[5].difficulty, .mask = kind}), rng_(17) {
        env_.reset(1, obs_);
    }

    float step() {
        const Mask<5> mask = env_.action_mask();
        int action = 0;
        do {
            action = static_cast<int>(rng_.below(5));
        } while (!mask[action]);
        const StepResult r = env_.step(action, obs_);
        if (r.terminated || r.truncated) env_.reset(rng_(), obs_);
        return r.reward + obs_[30];
    }

    const NavEnv& env() const { return env_; }

  private:
    NavEnv env_;
    Rng rng_;
    std::array<float, NavEnv::observation_size> obs_{};
};

void bench_step(const char* name, MaskKind kind) {
    StepDriver driver(kind);
    for (int i = 0; i < 2000; ++i) driver.step();  // leave the start cell
    BENCHMARK(name) { return driver.step(); };
}

// Mask inputs from a state the robot reached by driving for a while.
MaskInputs ready_inputs() {
    StepDriver driver(MaskKind::advanced);
    for (int i = 0; i < 5000; ++i) driver.step();
    const NavEnv& env = driver.env();
    MaskInputs in;
    in.readings = env.sonar_readings();
    in.touch_left = env.touch().left;
    in.touch_right = env.touch().right;
    in.wheel_left = static_cast<float>(env.wheel_speeds().left);
    in.wheel_right = static_cast<float>(env.wheel_speeds().right);
    in.target_angle = static_cast<float>(env.target_angle());
    return in;
}

}  // namespace

TEST_CASE("nav/step/none") { bench_step("nav/step/none", MaskKind::none); }

TEST_CASE("nav/step/simple") { bench_step("nav/step/simple", MaskKind::simple); }

TEST_CASE("nav/step/advanced") { bench_step("nav/step/advanced", MaskKind::advanced); }

TEST_CASE("mask/advanced") {
    const MaskInputs in = ready_inputs();
    LatchFlags flags;
    BENCHMARK("mask/advanced") {
        LatchFlags f = flags;
        return advanced_mask(in, f).bits();
    };
}

TEST_CASE("mask/simple") {
    const MaskInputs in = ready_inputs();
    BENCHMARK("mask/simple") { return simple_mask(in).bits(); };
}
