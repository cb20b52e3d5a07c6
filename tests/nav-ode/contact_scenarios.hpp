#pragma once
// Contact scenarios: fixed layouts and scripted actions, driven through the kinematic model
// (move_robot, read_touch) and the ODE model (OdeRobot) side by side, step by step. Used by the
// tests (unit-ode.cpp) and by maskrl-contact-table, which prints the divergence table of
// docs/nav-env.md.

#include <maskrl/envs/nav/geometry.hpp>
#include <maskrl/envs/nav/ode_robot.hpp>
#include <maskrl/envs/nav/robot.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

namespace contact_scenarios {

using namespace maskrl::envs::nav;

/// One scenario: the static shapes (the arena walls included), the start pose and the actions,
/// one per 32 ms control step.
struct Scenario {
    std::string name;
    std::vector<Shape> shapes;
    Pose start;
    std::vector<int> actions;
};

/// What one model did at each step (after the step).
struct Trace {
    std::vector<Pose> poses;
    std::vector<TouchReadings> touch;
};

inline double degrees(double rad) { return rad * 180.0 / std::numbers::pi; }
inline double radians(double deg) { return deg * std::numbers::pi / 180.0; }

/// The four arena walls (x, y = +-1.8), as map_shapes makes them.
inline std::vector<Shape> arena_walls() {
    const double a = 1.8;
    return {make_segment({-a, -a}, {a, -a}), make_segment({a, -a}, {a, a}),
            make_segment({a, a}, {-a, a}), make_segment({-a, a}, {-a, -a})};
}

/// `n` copies of `action`, appended to `actions`.
inline void repeat(std::vector<int>& actions, int action, int n) {
    actions.insert(actions.end(), static_cast<std::size_t>(n), action);
}

/// Full speed forward (4 steps of +0.25 per wheel), then `hold` steps keeping it.
inline std::vector<int> drive_forward(int hold) {
    std::vector<int> a;
    repeat(a, forward, 4);
    repeat(a, no_action, hold);
    return a;
}

/// Glancing at `approach_deg` between heading and the face of a 0.4 m box turned by
/// `box_deg`: the robot starts 0.12 m from the face's plane, its origin aimed so far past the
/// face's middle that the bumper meets the face near the middle (not at the box's corner).
inline Scenario glancing(double approach_deg, double box_deg) {
    const double b = radians(box_deg), al = radians(approach_deg);
    const Vec2 center{0.6, 0.0};
    const Vec2 inward{std::cos(b), std::sin(b)}, tangent{-std::sin(b), std::cos(b)};
    const Vec2 aim = center - 0.2 * inward + (0.07 / std::tan(al)) * tangent;
    const Vec2 heading = std::sin(al) * inward + std::cos(al) * tangent;
    const double start_distance = 0.12 / std::sin(al);
    Scenario s;
    s.name = "glancing " + std::to_string(static_cast<int>(approach_deg)) + " deg, box " +
             std::to_string(static_cast<int>(box_deg)) + " deg";
    s.shapes = arena_walls();
    s.shapes.push_back(make_rectangle(center, 0.4, 0.4, b));
    s.start = {aim - start_distance * heading, std::atan2(heading.y, heading.x)};
    s.actions = drive_forward(static_cast<int>(start_distance / 0.00128) + 120);
    return s;
}

/// The rear-left corner of the footprint, (-0.05, 0.07), 0.5 mm from the +x face of `obstacle`
/// (size_x by size_y), which covers the corner in y; then turning left swings the corner into it.
inline Scenario rear_corner(std::string name, double size_x, double size_y) {
    Scenario s;
    s.name = std::move(name);
    s.shapes = arena_walls();
    const double face_x = -footprint_half.x - 0.0005;
    s.shapes.push_back(make_rectangle({face_x - 0.5 * size_x, footprint_half.y - 0.3 * size_y},
                                      size_x, size_y, 0.0));
    s.start = {{0.0, 0.0}, 0.0};
    repeat(s.actions, turn_left, 4);
    repeat(s.actions, no_action, 90);
    return s;
}

/// Every scenario of the table, in its order.
inline std::vector<Scenario> all_scenarios() {
    std::vector<Scenario> list;
    {
        Scenario s;  // head-on into the +x arena wall, pressing, then backing off
        s.name = "head-on, wall";
        s.shapes = arena_walls();
        s.start = {{1.7, 0.0}, 0.0};
        s.actions = drive_forward(60);
        repeat(s.actions, backward, 8);
        repeat(s.actions, no_action, 30);
        list.push_back(std::move(s));
    }
    {
        Scenario s;  // head-on into a small box's face
        s.name = "head-on, small box";
        s.shapes = arena_walls();
        s.shapes.push_back(make_rectangle({0.2, 0.0}, 0.1, 0.1, 0.0));
        s.start = {{0.0, 0.0}, 0.0};
        s.actions = drive_forward(110);
        list.push_back(std::move(s));
    }
    for (double approach : {20.0, 60.0})
        for (double box : {0.0, 37.0}) list.push_back(glancing(approach, box));
    list.push_back(rear_corner("turn, rear corner on a box", 0.1, 0.1));
    list.push_back(rear_corner("turn, rear corner on a chair leg", 0.03, 0.031));
    {
        // Into a chair between its front legs, 35 degrees off the gap's axis, onto a rear leg;
        // then a turn to the right with the leg alongside.
        Scenario s;
        s.name = "between two chair legs";
        s.shapes = arena_walls();
        const Vec2 chair{0.0, 0.35};
        for (double lx : {-0.178, 0.178})
            for (double ly : {0.170, -0.185})
                s.shapes.push_back(make_rectangle(chair + Vec2{lx, ly}, 0.03, 0.031, 0.0));
        s.start = {{0.05, 0.2}, radians(90.0 + 35.0)};
        s.actions = drive_forward(250);
        repeat(s.actions, turn_right, 8);
        repeat(s.actions, no_action, 60);
        list.push_back(std::move(s));
    }
    {
        // Into the (+x, +y) arena corner facing it, then backing out and turning away.
        Scenario s;
        s.name = "backing out of an arena corner";
        s.shapes = arena_walls();
        s.start = {{1.62, 1.62}, radians(45.0)};
        s.actions = drive_forward(60);
        repeat(s.actions, backward, 8);
        repeat(s.actions, no_action, 60);
        repeat(s.actions, turn_left, 4);
        repeat(s.actions, no_action, 60);
        list.push_back(std::move(s));
    }
    return list;
}

/// Runs `s` through the kinematic model with the contact model `contact`.
inline Trace run_kinematic(const Scenario& s, ContactModel contact = ContactModel::axes) {
    World world;
    world.assign(s.shapes);
    Trace t;
    Pose pose = s.start;
    WheelSpeeds w;
    for (int a : s.actions) {
        w = apply_action(w, a);
        move_robot(pose, w, world, step_seconds, contact);
        t.poses.push_back(pose);
        t.touch.push_back(read_touch(pose, world));
    }
    return t;
}

/// Runs `s` through the ODE model.
inline Trace run_ode(const Scenario& s, OdeSettings settings = {}) {
    World world;
    world.assign(s.shapes);
    OdeRobot robot(settings);
    robot.reset(world, s.start);
    Trace t;
    Pose pose = s.start;
    WheelSpeeds w;
    for (int a : s.actions) {
        w = apply_action(w, a);
        robot.step(pose, w);
        t.poses.push_back(pose);
        t.touch.push_back(robot.touch());
    }
    return t;
}

/// How far two traces of one scenario diverge.
struct Divergence {
    double max_position = 0.0;    ///< largest distance between the poses at one step (m)
    double final_position = 0.0;  ///< distance at the last step (m)
    double max_yaw = 0.0;         ///< largest heading difference at one step (rad)
    double final_yaw = 0.0;       ///< heading difference at the last step (rad)
    double touch_agreement = 0.0; ///< share of steps where both bumpers read the same
    int touch_steps_a = 0, touch_steps_b = 0;  ///< steps with a bumper at 1, in each trace
};

inline bool any(TouchReadings t) { return t.left || t.right; }

/// Divergence of `b` from `a` (same scenario, same length).
inline Divergence compare(const Trace& a, const Trace& b) {
    Divergence d;
    const std::size_t n = std::min(a.poses.size(), b.poses.size());
    int agree = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const double dp = length(a.poses[i].position - b.poses[i].position);
        const double dy = std::abs(wrap_angle(a.poses[i].yaw - b.poses[i].yaw));
        d.max_position = std::max(d.max_position, dp);
        d.max_yaw = std::max(d.max_yaw, dy);
        d.final_position = dp;
        d.final_yaw = dy;
        agree += a.touch[i].left == b.touch[i].left && a.touch[i].right == b.touch[i].right;
        d.touch_steps_a += any(a.touch[i]);
        d.touch_steps_b += any(b.touch[i]);
    }
    d.touch_agreement = n ? static_cast<double>(agree) / static_cast<double>(n) : 1.0;
    return d;
}

/// Drives the ODE robot alone in an empty arena at constant wheel speeds for `steps` control
/// steps (after `ramp` steps of the actions that reach them) and returns its pose.
inline Pose ode_free_drive(WheelSpeeds target, int steps, OdeSettings settings = {}) {
    World world;
    world.assign(arena_walls());
    OdeRobot robot(settings);
    const Pose start{{0.0, 0.0}, 0.0};
    robot.reset(world, start);
    Pose pose = start;
    for (int i = 0; i < steps; ++i) robot.step(pose, target);
    return pose;
}

}  // namespace contact_scenarios
