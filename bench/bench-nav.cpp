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
    explicit StepDriver(MaskKind kind, ContactModel contact = ContactModel::axes)
        : env_({.difficulty = training_curriculum[5].difficulty, .mask = kind, .contact = contact}),
          rng_(17) {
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

void bench_step(const char* name, MaskKind kind, ContactModel contact = ContactModel::axes) {
    StepDriver driver(kind, contact);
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

TEST_CASE("nav/step/advanced/rigid") {
    bench_step("nav/step/advanced/rigid", MaskKind::advanced, ContactModel::rigid);
}

// One blocked control step alone: full speed at 20 degrees into the face of a 0.4 m box turned
// by 37 degrees, timed from the pose where the robot first met the face (so the collision
// response runs in full every time).
void bench_blocked_move(const char* name, ContactModel contact) {
    const double box_yaw = 37.0 * 3.14159265358979 / 180.0,
                 approach = 20.0 * 3.14159265358979 / 180.0;
    const Vec2 center{0.6, 0.0}, inward = unit(box_yaw), along = perp(inward);
    World world;
    world.assign({make_rectangle(center, 0.4, 0.4, box_yaw)});
    const Vec2 heading = std::sin(approach) * inward + std::cos(approach) * along;
    Pose start{center - 0.3 * inward - 0.25 * along, std::atan2(heading.y, heading.x)};
    for (int i = 0; i < 2000; ++i) {
        Pose next = start;
        if (move_robot(next, {1.0, 1.0}, world, step_seconds, contact).blocked) break;
        start = next;
    }
    Pose check = start;
    REQUIRE(move_robot(check, {1.0, 1.0}, world, step_seconds, contact).blocked);
    BENCHMARK(name) {
        Pose p = start;
        return move_robot(p, {1.0, 1.0}, world, step_seconds, contact).fraction + p.yaw;
    };
}

TEST_CASE("nav/move/blocked/axes") {
    bench_blocked_move("nav/move/blocked/axes", ContactModel::axes);
}

TEST_CASE("nav/move/blocked/rigid") {
    bench_blocked_move("nav/move/blocked/rigid", ContactModel::rigid);
}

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
