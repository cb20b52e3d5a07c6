// The navigation task's reward: each of the five terms in isolation, the 4-decimal rules, and
// the weighted sum under the training and evaluation weights.

#include <doctest/doctest.h>

#include <numbers>

#include "maskrl/envs/nav/reward.hpp"

namespace {

namespace nav = maskrl::envs::nav;
using nav::RewardInputs;
using nav::RewardResult;
using nav::RewardWeights;

// Half-way to the target, nothing close, target straight ahead, no contact, mid-episode.
RewardInputs quiet_inputs() {
    RewardInputs in;
    in.distance = 1.0;
    in.initial_distance = 2.0;
    in.angle = 0.0;
    in.previous_angle = 0.0;
    in.readings.fill(nav::sonar_max_reading);
    in.step = 100;
    in.step_limit = 1000;
    return in;
}

// A minimum well below every distance used here: no new-minimum bonus.
constexpr double far_below = 0.0;

RewardResult reward_of(const RewardInputs& in, double min_before = far_below) {
    return nav::step_reward(in, min_before, RewardWeights::training());
}

}  // namespace

TEST_CASE("reward: weight presets and the initial minimum") {
    constexpr RewardWeights training = RewardWeights::training();
    CHECK(training.distance == 1.0);
    CHECK(training.angle == 1.0);
    CHECK(training.sensors == 10.0);
    CHECK(training.reach == 1000.0);
    CHECK(training.collision == 100.0);
    constexpr RewardWeights evaluation = RewardWeights::evaluation();
    CHECK(evaluation.distance == 0.0);
    CHECK(evaluation.angle == 0.0);
    CHECK(evaluation.sensors == 0.0);
    CHECK(evaluation.reach == 1000.0);
    CHECK(evaluation.collision == 1.0);
    static_assert(nav::initial_min_distance(2.0) == 2.0 - 0.01);
    CHECK(nav::initial_min_distance(1.5) == doctest::Approx(1.49).epsilon(1e-15));
}

TEST_CASE("reward: normalised distance is clipped to [0, 1]") {
    CHECK(nav::normalised_distance(1.0, 2.0) == 0.5);
    CHECK(nav::normalised_distance(3.0, 2.0) == 1.0);
    CHECK(nav::normalised_distance(0.0, 2.0) == 0.0);
    CHECK(nav::normalised_distance(-1.0, 2.0) == 0.0);
    CHECK(nav::normalised_distance(0.5, 0.0) == 1.0);
    CHECK(nav::normalised_distance(0.0, 0.0) == 0.0);
}

TEST_CASE("reward: distance term, -d plus 1 on a new minimum at 4 decimals") {
    RewardInputs in = quiet_inputs();
    SUBCASE("no new minimum: -d, minimum kept") {
        const RewardResult r = reward_of(in, 0.5);
        CHECK(r.terms.distance == -0.5);
        CHECK(r.min_distance_after == 0.5);
    }
    SUBCASE("new minimum: 1 - d, minimum becomes the distance") {
        const RewardResult r = reward_of(in, 1.2);
        CHECK(r.terms.distance == 0.5);
        CHECK(r.min_distance_after == 1.0);
    }
    SUBCASE("d is clipped at 1 beyond the initial distance") {
        in.distance = 2.5;
        CHECK(reward_of(in, 0.5).terms.distance == -1.0);
        CHECK(reward_of(in, 3.0).terms.distance == 0.0);
    }
    SUBCASE("lower but equal at 4 decimals: no new minimum") {
        in.distance = 0.305144;
        const RewardResult r = reward_of(in, 0.305146);  // both 0.3051
        CHECK(r.terms.distance == doctest::Approx(-0.305144 / 2.0));
        CHECK(r.min_distance_after == 0.305146);
    }
    SUBCASE("lower at 4 decimals after rounding: new minimum, kept unrounded") {
        in.distance = 0.30514;                          // 0.3051
        const RewardResult r = reward_of(in, 0.30516);  // 0.3052
        CHECK(r.terms.distance == doctest::Approx(1.0 - 0.30514 / 2.0));
        CHECK(r.min_distance_after == 0.30514);
    }
    SUBCASE("equal distance: no new minimum") {
        CHECK(reward_of(in, 1.0).min_distance_after == 1.0);
        CHECK(reward_of(in, 1.0).terms.distance == -0.5);
    }
    SUBCASE("the first step after reset needs 1 cm of progress") {
        in.distance = 1.995;
        CHECK(reward_of(in, nav::initial_min_distance(2.0)).terms.distance ==
              doctest::Approx(-0.9975));
        in.distance = 1.9899;
        CHECK(reward_of(in, nav::initial_min_distance(2.0)).min_distance_after == 1.9899);
    }
}

TEST_CASE("reward: sensor term maps the sonar vote onto [-1, 0], rounded, times d") {
    RewardInputs in = quiet_inputs();
    in.distance = 2.0;  // d = 1
    SUBCASE("every sonar clear: 0") { CHECK(reward_of(in).terms.sensors == 0.0); }
    SUBCASE("reading exactly at its threshold counts as clear") {
        in.readings = nav::sonar_thresholds;
        CHECK(reward_of(in).terms.sensors == 0.0);
    }
    SUBCASE("one sonar close: vote 11/13 maps to -0.142847, rounded to -0.1428") {
        in.readings[6] = 3.0f;
        CHECK(reward_of(in).terms.sensors == doctest::Approx(-0.1428).epsilon(1e-12));
    }
    SUBCASE("two close: -0.285694 rounds to -0.2857") {
        in.readings[0] = 1.0f;
        in.readings[12] = 1.0f;
        CHECK(reward_of(in).terms.sensors == doctest::Approx(-0.2857).epsilon(1e-12));
    }
    SUBCASE("seven close: vote -1/13 just above -0.077 gives -0.9999") {
        for (int i = 0; i < 7; ++i) in.readings[i] = 0.0f;
        CHECK(reward_of(in).terms.sensors == doctest::Approx(-0.9999).epsilon(1e-12));
    }
    SUBCASE("eight or more close: clipped at -1") {
        for (int i = 0; i < 8; ++i) in.readings[i] = 0.0f;
        CHECK(reward_of(in).terms.sensors == -1.0);
        in.readings.fill(0.0f);
        CHECK(reward_of(in).terms.sensors == -1.0);
    }
    SUBCASE("scaled by d") {
        in.readings[6] = 3.0f;
        in.distance = 0.5;  // d = 0.25
        CHECK(reward_of(in).terms.sensors == doctest::Approx(-0.1428 * 0.25).epsilon(1e-12));
    }
}

TEST_CASE("reward: angle term") {
    RewardInputs in = quiet_inputs();  // d = 0.5: facing means |angle| <= pi/8
    const double facing_limit = std::numbers::pi / 8.0;
    SUBCASE("facing the target: +1") {
        in.angle = -facing_limit;
        in.previous_angle = -3.0;
        CHECK(reward_of(in).terms.angle == 1.0);
        in.previous_angle = 0.0;
        CHECK(reward_of(in).terms.angle == 1.0);
    }
    SUBCASE("not facing, |angle| decreased by more than 0.001: +1") {
        in.angle = 1.0;
        in.previous_angle = -1.0011;
        CHECK(reward_of(in).terms.angle == 1.0);
    }
    SUBCASE("not facing, |angle| increased by more than 0.001: -1") {
        in.angle = -1.0;
        in.previous_angle = 0.9989;
        CHECK(reward_of(in).terms.angle == -1.0);
    }
    SUBCASE("not facing, |angle| changed by at most 0.001: 0") {
        in.angle = 1.0;
        in.previous_angle = 1.0009;
        CHECK(reward_of(in).terms.angle == 0.0);
        in.previous_angle = 0.9991;
        CHECK(reward_of(in).terms.angle == 0.0);
        in.previous_angle = 1.0;
        CHECK(reward_of(in).terms.angle == 0.0);
    }
    SUBCASE("the facing cone narrows with d") {
        in.angle = 0.5;  // > pi/8 at d = 0.5, < pi/4 at d = 1
        in.previous_angle = 0.5;
        CHECK(reward_of(in).terms.angle == 0.0);
        in.distance = 2.0;
        CHECK(reward_of(in).terms.angle == 1.0);
    }
    SUBCASE("zeroed while touching") {
        in.touch_right = true;
        CHECK(reward_of(in).terms.angle == 0.0);
    }
    SUBCASE("zeroed while the sensor term is non-zero") {
        in.readings[3] = 2.0f;
        CHECK(reward_of(in).terms.sensors != 0.0);
        CHECK(reward_of(in).terms.angle == 0.0);
    }
}

TEST_CASE("reward: reach term and the end of the episode") {
    RewardInputs in = quiet_inputs();
    in.step = 250;
    in.step_limit = 1000;
    SUBCASE("not below 0.1 m: not reached") {
        in.distance = 0.1;
        const RewardResult r = reward_of(in);
        CHECK_FALSE(r.reached);
        CHECK(r.terms.reach == 0.0);
    }
    SUBCASE("below 0.1 m: 1 - 0.5 t/T, reached") {
        in.distance = 0.0999;
        const RewardResult r = reward_of(in);
        CHECK(r.reached);
        CHECK(r.terms.reach == 0.875);
    }
    SUBCASE("at t = 0 worth 1, at t = T worth 0.5") {
        in.distance = 0.05;
        in.step = 0;
        CHECK(reward_of(in).terms.reach == 1.0);
        in.step = 1000;
        CHECK(reward_of(in).terms.reach == 0.5);
    }
}

TEST_CASE("reward: collision term") {
    RewardInputs in = quiet_inputs();
    CHECK(reward_of(in).terms.collision == 0.0);
    in.touch_left = true;
    CHECK(reward_of(in).terms.collision == -1.0);
    in.touch_left = false;
    in.touch_right = true;
    CHECK(reward_of(in).terms.collision == -1.0);
    in.touch_left = true;
    CHECK(reward_of(in).terms.collision == -1.0);
}

TEST_CASE("reward: weighted sum of the terms") {
    RewardInputs in = quiet_inputs();
    in.distance = 0.05;  // reached, d = 0.025, new minimum below
    in.initial_distance = 2.0;
    in.readings[6] = 3.0f;  // sensor term -0.1428 * d, angle term zeroed
    in.touch_left = true;
    in.step = 500;
    in.step_limit = 1000;
    const double d = 0.025;
    const double dr = 1.0 - d, dsr = -0.1428 * d, rtr = 0.75, cr = -1.0;

    const RewardResult training = nav::step_reward(in, 0.2, RewardWeights::training());
    CHECK(training.terms.distance == doctest::Approx(dr));
    CHECK(training.terms.angle == 0.0);
    CHECK(training.terms.sensors == doctest::Approx(dsr));
    CHECK(training.terms.reach == rtr);
    CHECK(training.terms.collision == cr);
    CHECK(training.reward == doctest::Approx(dr + 10.0 * dsr + 1000.0 * rtr + 100.0 * cr));
    CHECK(training.reached);
    CHECK(training.min_distance_after == 0.05);

    const RewardResult evaluation = nav::step_reward(in, 0.2, RewardWeights::evaluation());
    CHECK(evaluation.reward == doctest::Approx(1000.0 * rtr - 1.0));

    // Evaluation away from the target: minus 1 per step in contact, else nothing.
    in.distance = 1.0;
    CHECK(nav::step_reward(in, 0.2, RewardWeights::evaluation()).reward == -1.0);
    in.touch_left = false;
    CHECK(nav::step_reward(in, 0.2, RewardWeights::evaluation()).reward == 0.0);
}
