#pragma once
/// \file
/// The navigation task's two action masks (Tsampazis et al., Fig. 2, and the authors' deepworlds
/// `find_and_avoid_v2` code): the paper's *simple* mask, written from its prose, and the
/// *advanced* mask, which follows the authors' code step by step (docs/nav-env.md, "Masks").
///
/// Both are pure functions of the robot's sensors; the advanced mask also carries two latched
/// "touched an obstacle" flags from one step to the next, which the caller keeps (one `LatchFlags`
/// per environment, reset to `{}` at the start of an episode). "No action" is never masked, so
/// every mask allows at least one action.

#include <cmath>
#include <optional>
#include <string_view>

#include "maskrl/envs/nav/constants.hpp"
#include "maskrl/mask.hpp"

namespace maskrl::envs::nav {

/// What the masks look at in one step.
struct MaskInputs {
    SonarReadings readings{};   ///< sonar readings (cm, 0..100), index 0 = leftmost
    bool touch_left = false;    ///< left bumper touch sensor reads 1
    bool touch_right = false;   ///< right bumper touch sensor reads 1
    float wheel_left = 0.0f;    ///< current left wheel speed, [-1, 1]
    float wheel_right = 0.0f;   ///< current right wheel speed, [-1, 1]
    float target_angle = 0.0f;  ///< radians from heading to target, + = target to the left
};

/// The advanced mask's latched "touched an obstacle on this side" flags, kept between steps.
struct LatchFlags {
    bool left = false;   ///< latched for the left side: back out turning right
    bool right = false;  ///< latched for the right side: back out turning left
    /// Flags compare equal when both sides agree.
    bool operator==(const LatchFlags&) const = default;
};

/// Which mask an agent uses.
enum class MaskKind { none, simple, advanced };

/// Half of the sonar range (cm): a reading at or below it counts as "detecting" an obstacle.
inline constexpr float sonar_detect_reading = 50.0f;
/// |target angle| (rad) below which the target counts as straight ahead.
inline constexpr float target_ahead_angle = 0.1f;
/// Difference of the left and right proximity sums (cm) that decides which way out is clearer.
inline constexpr double proximity_sum_margin = 5.0;

namespace detail {

/// Whether sensor `i` reads below its minimum threshold (its u_i > 0).
inline bool below_threshold(const SonarReadings& readings, int i) {
    return readings[i] < sonar_thresholds[i];
}

/// Whether any sensor in the inclusive index range [first, last] reads below its threshold.
inline bool any_below_threshold(const SonarReadings& readings, int first, int last) {
    for (int i = first; i <= last; ++i)
        if (below_threshold(readings, i)) return true;
    return false;
}

/// u_i = threshold_i - reading_i where the reading is below its threshold, else 0 (cm).
inline double proximity(const SonarReadings& readings, int i) {
    if (!below_threshold(readings, i)) return 0.0;
    return static_cast<double>(sonar_thresholds[i]) - static_cast<double>(readings[i]);
}

/// Sum of u_i over the inclusive index range [first, last] (cm).
inline double proximity_sum(const SonarReadings& readings, int first, int last) {
    double sum = 0.0;
    for (int i = first; i <= last; ++i) sum += proximity(readings, i);
    return sum;
}

}  // namespace detail

/// The advanced mask (paper Fig. 2, as the authors' code runs it): reads the sensors, updates the
/// latched touch flags in `flags`, and returns the allowed actions. The five steps below are the
/// specification's five steps, in order.
inline Mask<action_count> advanced_mask(const MaskInputs& in, LatchFlags& flags) {
    using detail::any_below_threshold;
    const SonarReadings& readings = in.readings;
    Mask<action_count> mask = Mask<action_count>::all();

    // 1. Backward is masked while neither wheel turns forward (stopped or already reversing).
    if (in.wheel_left <= 0.0f && in.wheel_right <= 0.0f) mask.forbid(backward);

    // 2. What the distance sensors say.
    bool detecting = false;  // some sensor reads at most half range
    for (float reading : readings) detecting = detecting || reading <= sonar_detect_reading;
    bool front_very_close = false;  // a frontal sensor reads below half its threshold
    for (int i = front_first; i <= front_last; ++i)
        front_very_close = front_very_close || readings[i] < sonar_thresholds[i] / 2.0f;
    const bool any_close = any_below_threshold(readings, 0, sonar_count - 1);  // some u_i > 0
    const bool left_close = any_below_threshold(readings, left_first, left_last);
    const bool right_close = any_below_threshold(readings, right_first, right_last);

    // 3. Touch part: a bump latches its side until the robot is clear of every threshold.
    const bool touching = in.touch_left || in.touch_right;
    if (touching) {
        mask.forbid(forward);
        mask.allow(backward);
        flags.left = flags.left || in.touch_left;
        flags.right = flags.right || in.touch_right;
    } else if (!any_close) {
        flags = {};
    }

    // 4. While latched: back out, turning away from the side that touched.
    if (flags.left || flags.right) {
        mask.forbid(forward);
        mask.allow(backward);
        if (flags.left && !flags.right) {
            mask.forbid(turn_left);
            mask.allow(turn_right);
        } else if (flags.right && !flags.left) {
            mask.forbid(turn_right);
            mask.allow(turn_left);
        }
        return mask;
    }

    // 5. Distance-sensor part.
    const float angle = in.target_angle;
    if (front_very_close) mask.forbid(forward);
    if (!detecting && std::abs(angle) < target_ahead_angle) {
        mask.forbid(turn_left);
        mask.forbid(turn_right);
    }
    if (!right_close && (angle <= -target_ahead_angle || left_close)) mask.forbid(turn_left);
    if (!left_close && (angle >= target_ahead_angle || right_close)) mask.forbid(turn_right);
    if (left_close && right_close) {
        const double left_sum = detail::proximity_sum(readings, left_first, left_last);
        const double right_sum = detail::proximity_sum(readings, right_first, right_last);
        const double sum_difference = left_sum - right_sum;
        if (sum_difference < -proximity_sum_margin) {
            mask.allow(turn_left);  // the left side is clearer
        } else if (sum_difference > proximity_sum_margin) {
            mask.allow(turn_right);  // the right side is clearer
        } else {
            flags = {.left = true, .right = true};  // boxed in: back out from the next step
        }
    }
    return mask;
}

/// The simple mask (paper's prose; no code was published): forward is masked when a frontal
/// sensor reads below its threshold, backward when no sensor does, left (right) when a sensor of
/// the left (right) slice does. Touch sensors, wheel speeds and the target are not used.
inline Mask<action_count> simple_mask(const MaskInputs& in) {
    using detail::any_below_threshold;
    const SonarReadings& readings = in.readings;
    Mask<action_count> mask = Mask<action_count>::all();
    if (any_below_threshold(readings, front_first, front_last)) mask.forbid(forward);
    if (!any_below_threshold(readings, 0, sonar_count - 1)) mask.forbid(backward);
    if (any_below_threshold(readings, left_first, left_last)) mask.forbid(turn_left);
    if (any_below_threshold(readings, right_first, right_last)) mask.forbid(turn_right);
    return mask;
}

/// The action that carries on the wheels' current motion: forward or backward when they drive
/// the robot on, else the turn they make, else no_action (the wheels stand still).
constexpr int continuing_action(float wheel_left, float wheel_right) {
    const float drive = wheel_left + wheel_right, turn = wheel_right - wheel_left;
    if (drive > 0) return forward;
    if (drive < 0) return backward;
    if (turn > 0) return turn_left;
    if (turn < 0) return turn_right;
    return no_action;
}

/// The stall escape (ours, not the paper's): for a robot whose wheels turn but which has not
/// moved, every action but keeping the speeds and carrying on the current motion, whatever the
/// selected mask allowed. Such a robot is wedged on an obstacle that no bumper switch feels (a
/// rear corner or the side behind the bumper), where the advanced mask's touch latch leaves it
/// only actions that push it back into the obstacle (docs/RESULTS.md).
constexpr Mask<action_count> stall_escape_mask(const MaskInputs& in) {
    Mask<action_count> mask = Mask<action_count>::all();
    mask.forbid(no_action);
    mask.forbid(continuing_action(in.wheel_left, in.wheel_right));
    return mask;
}

/// The mask kind's name: "none", "simple" or "advanced".
constexpr std::string_view to_string(MaskKind kind) {
    switch (kind) {
        case MaskKind::none:
            return "none";
        case MaskKind::simple:
            return "simple";
        case MaskKind::advanced:
            return "advanced";
    }
    return "unknown";
}

/// The mask kind named `name` ("none", "simple" or "advanced"), or nothing for any other text.
constexpr std::optional<MaskKind> parse_mask_kind(std::string_view name) {
    for (MaskKind kind : {MaskKind::none, MaskKind::simple, MaskKind::advanced})
        if (name == to_string(kind)) return kind;
    return std::nullopt;
}

}  // namespace maskrl::envs::nav
