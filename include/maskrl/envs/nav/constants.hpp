#pragma once
/// \file
/// Fixed numbers of the robot-navigation task (Tsampazis et al., "Deep reinforcement learning
/// with action masking for differential-drive robot navigation using low-cost sensors", and the
/// authors' deepworlds `find_and_avoid_v2` code), shared by the simulator, masks and reward.

#include <array>

namespace maskrl::envs::nav {

/// Number of ultrasonic distance sensors; index 0 points left (+90 deg), 6 ahead, 12 right.
inline constexpr int sonar_count = 13;

/// Sonar readings in centimetres, 0 (touching) .. 100 (nothing within 1 m or no echo).
using SonarReadings = std::array<float, sonar_count>;

/// Per-sensor "minimum thresholds" (cm): a reading below its threshold is an obstacle too close.
inline constexpr SonarReadings sonar_thresholds = {8.0f,  8.0f,  8.0f,  10.15f, 14.7f,
                                                   13.15f, 12.7f, 13.15f, 14.7f, 10.15f,
                                                   8.0f,  8.0f,  8.0f};

/// Sensor slices used by the masks (inclusive index ranges).
inline constexpr int left_first = 0, left_last = 4;
inline constexpr int front_first = 4, front_last = 8;
inline constexpr int right_first = 8, right_last = 12;

/// The five discrete actions.
enum Action : int { forward = 0, backward = 1, turn_left = 2, turn_right = 3, no_action = 4 };
inline constexpr int action_count = 5;

/// Maximum sonar value (cm): what a sensor reads with no echo, and what a denied sensor reads.
inline constexpr float sonar_max_reading = 100.0f;

}  // namespace maskrl::envs::nav
