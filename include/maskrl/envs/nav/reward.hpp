#pragma once
/// \file
/// The navigation task's reward (Tsampazis et al., section 3.2, as the authors' deepworlds
/// `find_and_avoid_v2` code computes it; docs/nav-env.md, "Reward"): five terms, each in
/// [-1, 1] before weighting,
///
///     R = w_distance·dr + w_angle·ar + w_sensors·dsr + w_reach·rtr + w_collision·cr.
///
/// `step_reward` computes one step that is *not* the first of an episode. The reward of an
/// episode's first step is 0 by the specification; applying that rule (and resetting the
/// minimum distance with `initial_min_distance`) is the environment's job, not this header's.

#include <algorithm>
#include <cmath>
#include <numbers>

#include "maskrl/envs/nav/constants.hpp"

namespace maskrl::envs::nav {

/// Weights of the five reward terms.
struct RewardWeights {
    double distance = 1.0;     ///< dr: getting closer, and reaching new minimum distances
    double angle = 1.0;        ///< ar: turning towards the target
    double sensors = 10.0;     ///< dsr: keeping the sonars clear of obstacles
    double reach = 1000.0;     ///< rtr: reaching the target (sooner is better)
    double collision = 100.0;  ///< cr: touching an obstacle or a wall
    /// Not the authors': a cost per step (sc = -1 every step), 0 in their reward.
    double step_cost = 0.0;
    /// Not the authors': potential-based progress shaping, paid once per decision by the
    /// environment (not by step_reward): progress · (progress_gamma · Φ(s') − Φ(s)) with
    /// Φ = 1 − d, and Φ(s') = 0 when the decision ends the episode by termination (Ng, Harada
    /// and Russell, 1999: such a term leaves the optimal policy unchanged). 0 in their reward.
    double progress = 0.0;
    /// The discount of the shaping term: the learner's gamma per decision.
    double progress_gamma = 1.0;

    /// The weights used in training: 1, 1, 10, 1000, 100.
    static constexpr RewardWeights training() { return {}; }
    /// The weights used in evaluation: 0, 0, 0, 1000, 1 (success, minus 1 per step in contact).
    static constexpr RewardWeights evaluation() {
        return {.distance = 0.0, .angle = 0.0, .sensors = 0.0, .reach = 1000.0, .collision = 1.0};
    }
    /// A training reward without the terms that pay for standing still (dr, ar): progress
    /// shaping (weight 100: closing the whole initial distance is worth 100), a cost of 0.01
    /// per step, the sensor weight cut to 1, and the authors' reach and collision weights.
    static constexpr RewardWeights progress_shaping() {
        return {.distance = 0.0, .angle = 0.0, .sensors = 1.0, .reach = 1000.0, .collision = 100.0,
                .step_cost = 0.01, .progress = 100.0};
    }
};

/// What the reward looks at in one step.
struct RewardInputs {
    double distance = 0.0;          ///< distance from the robot to the target now (m)
    double initial_distance = 0.0;  ///< distance to the target at reset (m)
    double angle = 0.0;             ///< signed angle from heading to target now (rad, + = left)
    double previous_angle = 0.0;    ///< the same angle one step earlier (rad)
    SonarReadings readings{};       ///< sonar readings (cm, 0..100), index 0 = leftmost
    bool touch_left = false;        ///< left bumper touch sensor reads 1
    bool touch_right = false;       ///< right bumper touch sensor reads 1
    long long step = 0;             ///< t: the step's index in the episode
    long long step_limit = 1;       ///< T: the episode's step limit (> 0)
};

/// The five terms of one step's reward, unweighted, each in [-1, 1].
struct RewardTerms {
    double distance = 0.0;   ///< dr = -d, plus 1 on a new minimum distance
    double angle = 0.0;      ///< ar: +1 facing or turning towards the target, -1 turning away
    double sensors = 0.0;    ///< dsr: -1 (boxed in) .. 0 (every sonar clear), times d
    double reach = 0.0;      ///< rtr = 1 - 0.5·t/T on the step that reaches the target, else 0
    double collision = 0.0;  ///< cr = -1 while a touch sensor reads 1, else 0
    double step = 0.0;       ///< sc = -1 on every step
    double progress = 0.0;   ///< the shaping term γΦ(s') − Φ(s), on a decision's last step
};

/// One step's reward and what the episode must remember of it.
struct RewardResult {
    double reward = 0.0;              ///< weighted sum of the terms
    double min_distance_after = 0.0;  ///< the episode's minimum distance, updated by this step
    bool reached = false;             ///< the target is reached: the episode ends
    RewardTerms terms;                ///< the unweighted terms
};

/// Distance to the target (m) below which the target counts as reached.
inline constexpr double reach_distance = 0.1;
/// A change of |angle| (rad) larger than this counts as turning towards or away from the target.
inline constexpr double angle_change_margin = 0.001;
/// The mean sonar vote (+1 clear, -1 close) that maps to the sensor term's worst value, -1; a
/// boxed-in robot can only make about seven sonars read low (mean 1 - 2·7/13 ≈ -0.077).
inline constexpr double boxed_in_sonar_vote = -0.077;

/// d: distance divided by the initial distance, clipped to [0, 1] (as in the observation). With a
/// zero initial distance, d is 0 at the target and 1 elsewhere.
inline double normalised_distance(double distance, double initial_distance) {
    if (!(initial_distance > 0.0)) return distance > 0.0 ? 1.0 : 0.0;
    return std::clamp(distance / initial_distance, 0.0, 1.0);
}

/// The episode's minimum distance at reset: the initial distance less 1 cm, so that the first
/// new-minimum bonus needs real progress.
constexpr double initial_min_distance(double initial_distance) { return initial_distance - 0.01; }

/// The shaping potential Φ = 1 − d of a state at normalised distance d (1 at the target, 0 at
/// the start distance or farther).
inline double progress_potential(double distance, double initial_distance) {
    return 1.0 - normalised_distance(distance, initial_distance);
}

namespace detail {

/// `x` rounded to 4 decimals, as an integer count of 1e-4 (ties away from zero).
inline long long in_ten_thousandths(double x) { return std::llround(x * 1e4); }

/// `x` rounded to 4 decimals (ties away from zero).
inline double round_4_decimals(double x) { return std::round(x * 1e4) / 1e4; }

/// The mean over the sonars of +1 (reading at or above its threshold) or -1 (below it).
inline double mean_sonar_vote(const SonarReadings& readings) {
    int votes = 0;
    for (int i = 0; i < sonar_count; ++i) votes += readings[i] >= sonar_thresholds[i] ? 1 : -1;
    return static_cast<double>(votes) / sonar_count;
}

}  // namespace detail

/// The reward of one step (not an episode's first), given the episode's minimum distance to the
/// target before this step (`initial_min_distance` at reset), and the weights.
///
/// The authors' code rounds in two places, which this function reproduces: a new minimum is a
/// distance whose 4-decimal rounding is below the rounded minimum (the stored minimum itself is
/// kept unrounded), and the sensor term's mapped value is rounded to 4 decimals before it is
/// multiplied by d.
inline RewardResult step_reward(const RewardInputs& in, double min_distance_before,
                                const RewardWeights& w) {
    RewardResult result;
    RewardTerms& terms = result.terms;
    const double d = normalised_distance(in.distance, in.initial_distance);
    const bool touching = in.touch_left || in.touch_right;

    // dr: -d, plus 1 on a step that reaches a new minimum distance (compared at 4 decimals).
    const bool new_minimum =
        detail::in_ten_thousandths(in.distance) < detail::in_ten_thousandths(min_distance_before);
    terms.distance = -d + (new_minimum ? 1.0 : 0.0);
    result.min_distance_after = new_minimum ? in.distance : min_distance_before;

    // dsr: the mean sonar vote, mapped linearly from [boxed_in_sonar_vote, 1] onto [-1, 0] with
    // clipping, rounded to 4 decimals, then scaled by d so that it matters less near the target.
    const double vote = detail::mean_sonar_vote(in.readings);
    const double mapped = std::clamp((vote - 1.0) / (1.0 - boxed_in_sonar_vote), -1.0, 0.0);
    terms.sensors = detail::round_4_decimals(mapped) * d;

    // ar: +1 when facing the target (|angle| within (pi/4)·d); otherwise +1 / -1 / 0 as |angle|
    // shrinks / grows / stays; zeroed near obstacles so that the robot may turn away to avoid them.
    const double abs_angle = std::abs(in.angle);
    const double abs_previous_angle = std::abs(in.previous_angle);
    if (touching || terms.sensors != 0.0) {
        terms.angle = 0.0;
    } else if (abs_angle <= std::numbers::pi / 4.0 * d) {
        terms.angle = 1.0;
    } else if (abs_angle < abs_previous_angle - angle_change_margin) {
        terms.angle = 1.0;
    } else if (abs_angle > abs_previous_angle + angle_change_margin) {
        terms.angle = -1.0;
    } else {
        terms.angle = 0.0;
    }

    // rtr: reaching the target ends the episode; reaching it sooner is worth more.
    result.reached = in.distance < reach_distance;
    if (result.reached) {
        terms.reach = 1.0 - 0.5 * static_cast<double>(in.step) / static_cast<double>(in.step_limit);
    }

    // cr: every step in contact with an obstacle or a wall costs.
    terms.collision = touching ? -1.0 : 0.0;
    terms.step = -1.0;

    result.reward = w.distance * terms.distance + w.angle * terms.angle +
                    w.sensors * terms.sensors + w.reach * terms.reach +
                    w.collision * terms.collision;
    if (w.step_cost != 0.0) result.reward += w.step_cost * terms.step;  // the authors' sum as is
    return result;
}

}  // namespace maskrl::envs::nav
