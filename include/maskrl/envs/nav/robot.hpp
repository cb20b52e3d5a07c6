#pragma once
/// \file
/// The differential-drive robot of the navigation task: wheel-speed actions, kinematics
/// integrated exactly over a control step, collision response against the static world, the
/// two bumper touch sensors and the 13 sonars (Webots "sonar" distance-sensor model). Numbers
/// are those of docs/nav-env.md and the task specification.

#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <string_view>
#include <vector>

#include "maskrl/envs/nav/constants.hpp"
#include "maskrl/envs/nav/contact.hpp"
#include "maskrl/envs/nav/geometry.hpp"
#include "maskrl/random.hpp"

namespace maskrl::envs::nav {

/// Control step (s): Webots' default basic time step.
inline constexpr double step_seconds = 0.032;
/// Wheel radius (m).
inline constexpr double wheel_radius = 0.04;
/// Distance between the wheels (m).
inline constexpr double wheel_separation = 0.12;
/// How much one action changes a wheel's target speed (rad/s).
inline constexpr double wheel_speed_increment = 0.25;
/// Largest wheel speed magnitude (rad/s).
inline constexpr double wheel_speed_max = 1.0;

/// Half extents of the footprint (body and wheels): x in [-0.05, 0.05], y in [-0.07, 0.07].
inline constexpr Vec2 footprint_half{0.05, 0.07};
/// Bumper capsule radius (m).
inline constexpr double bumper_radius = 0.015;
/// x of the bumper capsules' axes in the robot frame.
inline constexpr double bumper_x = 0.0475;
/// |y| of the inner and outer ends of each bumper capsule's axis.
inline constexpr double bumper_y_inner = 0.006, bumper_y_outer = 0.056;
/// A touch sensor reads 1 while its capsule is within this distance of a shape (m).
inline constexpr double contact_tolerance = 2e-5;
/// Coulomb friction coefficient between robot and obstacles when it slides along them
/// (Webots' default contact `coulombFriction` is 1).
inline constexpr double contact_friction = 1.0;
/// Radius of a circle around the robot origin holding the footprint and both bumpers.
inline constexpr double robot_reach = 0.0885;

/// How the kinematic model resolves a blocked motion (NavConfig::contact).
enum class ContactModel : int {
    /// The first model (the default until the rigid model replaces it, and the one every agent
    /// trained before it ran on): the remaining turn in place, then the remaining displacement
    /// along the arena's x, then its y axis, with friction when one axis is opposed.
    axes = 0,
    /// Rigid contact: the rest of the motion resolved along each contact's normal and tangent,
    /// with Coulomb friction, in the robot's mass metric (contact.hpp), so a corner that blocks
    /// a turn pushes the body away and a face is slid along whatever its orientation.
    rigid = 1,
};

/// The name of a contact model: "axes" or "rigid".
constexpr std::string_view contact_model_name(ContactModel m) {
    return m == ContactModel::rigid ? "rigid" : "axes";
}

/// The contact model named `name` ("axes" or "rigid"), or nothing.
constexpr std::optional<ContactModel> parse_contact_model(std::string_view name) {
    if (name == "axes") return ContactModel::axes;
    if (name == "rigid") return ContactModel::rigid;
    return std::nullopt;
}

/// The rigid model's resistance to turning, as a radius of gyration (m): the contact solve
/// weighs a turn of dyaw like a translation of this times dyaw. The robot's own mass gives
/// about 0.047 m (the 0.5 kg body, I = m (a^2 + b^2) / 12, and the two 0.1 kg wheels at
/// y = +-0.06), but its heading is held by its wheels, driven at their commanded speeds on a
/// floor with friction 1, not by its inertia: in ODE (docs/nav-env.md) a robot sliding along a
/// face keeps its heading to 0.3 degrees, where 0.047 m turns it square to the face. From 1 m
/// up the contact scenarios' end poses hardly change (0.2 / 1 / 10 m: docs/nav-env.md); 10 m
/// keeps the heading of a robot sliding 0.3 m along a face to 0.002 degrees (1 m: 0.17).
inline constexpr double rigid_turn_resistance = 10.0;
/// Coulomb friction of the rigid model between robot and obstacles. 0 is measured, not assumed
/// (docs/nav-env.md): in ODE, with Webots' friction 1 on every contact, a robot pushing a face at
/// 20 or 60 degrees slides along it at the whole tangential part of its commanded motion
/// (the wheels' floor friction, which ODE bounds per arena axis, pushes it along as hard as the
/// face's friction holds it back); friction 0.25, 0.5 and 1 here end 23 to 153 mm away from it.
inline constexpr double rigid_contact_friction = 0.0;
/// Contacts within this gap (m) constrain the rigid model's sliding (the blocked pose it starts
/// from is within 0.5 um of the obstacle; features this close must not be moved into either).
inline constexpr double rigid_contact_reach = 1e-4;

/// Sonar mounting point in the robot frame (all 13 share it).
inline constexpr Vec2 sonar_origin{0.051, 0.0};
/// Sonar range (m): nothing farther is seen.
inline constexpr double sonar_range = 1.0;
/// Rays per sonar, spread evenly over the aperture.
inline constexpr int sonar_rays = 4;
/// Sonar aperture (rad): the rays lie at -0.05, -0.05/3, +0.05/3, +0.05 around its axis.
inline constexpr double sonar_aperture = 0.1;
/// A sonar ray returns no echo when its angle of incidence exceeds this (rad, 22.5 degrees).
inline constexpr double sonar_max_incidence = 22.5 * std::numbers::pi / 180.0;

/// Yaw of sonar `i` in the robot frame: 90 degrees (left) down to -90 (right), 15 apart.
constexpr double sonar_yaw(int i) { return (90.0 - 15.0 * i) * std::numbers::pi / 180.0; }

/// Where the robot is: position of its origin (between the wheels) and heading.
struct Pose {
    Vec2 position;     ///< metres, arena frame
    double yaw = 0.0;  ///< heading (rad), counter-clockwise from +x
    /// Exact equality (for reproducibility checks).
    constexpr bool operator==(const Pose&) const = default;
};

/// Target angular speeds of the two wheels (rad/s), each in [-1, 1].
struct WheelSpeeds {
    double left = 0.0;   ///< left wheel
    double right = 0.0;  ///< right wheel
    /// Exact equality.
    constexpr bool operator==(const WheelSpeeds&) const = default;
};

/// The wheel speeds after `action` (forward, backward, turn_left, turn_right, no_action):
/// each wheel moves by +-0.25 and saturates at +-1.
constexpr WheelSpeeds apply_action(WheelSpeeds w, int action) {
    double dl = 0.0, dr = 0.0;
    switch (action) {
        case forward:
            dl = dr = wheel_speed_increment;
            break;
        case backward:
            dl = dr = -wheel_speed_increment;
            break;
        case turn_left:
            dl = -wheel_speed_increment, dr = wheel_speed_increment;
            break;
        case turn_right:
            dl = wheel_speed_increment, dr = -wheel_speed_increment;
            break;
        default:
            break;
    }
    return {std::clamp(w.left + dl, -wheel_speed_max, wheel_speed_max),
            std::clamp(w.right + dr, -wheel_speed_max, wheel_speed_max)};
}

/// Linear speed (m/s) of the robot origin.
constexpr double linear_speed(WheelSpeeds w) { return wheel_radius * 0.5 * (w.left + w.right); }
/// Turn rate (rad/s), positive counter-clockwise.
constexpr double turn_rate(WheelSpeeds w) {
    return wheel_radius * (w.right - w.left) / wheel_separation;
}

/// The pose after driving `seconds` at constant wheel speeds, integrated exactly: the origin
/// moves along a circular arc, i.e. along the chord of length 2 (v / w) sin(w t / 2) at heading
/// yaw + w t / 2, which tends to the straight line v t as w -> 0 (no division by zero).
inline Pose integrate(const Pose& pose, WheelSpeeds w, double seconds) {
    const double v = linear_speed(w), omega = turn_rate(w);
    const double half_turn = 0.5 * omega * seconds;
    const double sinc = std::abs(half_turn) < 1e-9 ? 1.0 : std::sin(half_turn) / half_turn;
    const double chord = v * seconds * sinc;
    const double heading = pose.yaw + half_turn;
    return {
        {pose.position.x + chord * std::cos(heading), pose.position.y + chord * std::sin(heading)},
        pose.yaw + 2.0 * half_turn};
}

/// The robot's collision shapes at a pose: footprint rectangle and the two bumper axes (each a
/// capsule of radius `bumper_radius` around its segment).
struct RobotShape {
    std::array<Vec2, 4> body{};          ///< footprint corners, counter-clockwise
    std::array<Vec2, 2> bumper_left{};   ///< left capsule axis (inner, outer end)
    std::array<Vec2, 2> bumper_right{};  ///< right capsule axis (inner, outer end)

    /// The footprint as a convex view.
    ConvexView body_view() const { return {body.data(), 4, 0.0}; }
    /// The left bumper capsule as a convex view.
    ConvexView left_view() const { return {bumper_left.data(), 2, bumper_radius}; }
    /// The right bumper capsule as a convex view.
    ConvexView right_view() const { return {bumper_right.data(), 2, bumper_radius}; }
};

/// The robot's collision shapes at `pose`.
inline RobotShape robot_shape(const Pose& pose) {
    const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
    auto to_world = [&](double x, double y) { return pose.position + rotate({x, y}, c, s); };
    const double hx = footprint_half.x, hy = footprint_half.y;
    RobotShape r;
    r.body = {to_world(-hx, -hy), to_world(hx, -hy), to_world(hx, hy), to_world(-hx, hy)};
    r.bumper_left = {to_world(bumper_x, bumper_y_inner), to_world(bumper_x, bumper_y_outer)};
    r.bumper_right = {to_world(bumper_x, -bumper_y_inner), to_world(bumper_x, -bumper_y_outer)};
    return r;
}

/// Radius of a circle about the footprint's centre holding the footprint.
inline constexpr double footprint_reach = 0.08603;
/// Radius of a circle about a bumper axis's midpoint holding the capsule.
inline constexpr double bumper_reach = 0.5 * (bumper_y_outer - bumper_y_inner) + bumper_radius;

/// Whether the robot at `robot` overlaps (or touches) the world shape `s`. Each part is first
/// checked against the shape's bounding circle, the exact convex test runs only when that
/// cannot rule it out.
inline bool robot_overlaps(const RobotShape& robot, const Shape& s) {
    const ConvexView other = s.convex();
    const Vec2 body_center = 0.5 * (robot.body[0] + robot.body[2]);
    if (bound_within(s, body_center, footprint_reach) && convex_overlap(robot.body_view(), other))
        return true;
    const Vec2 left_center = 0.5 * (robot.bumper_left[0] + robot.bumper_left[1]);
    if (bound_within(s, left_center, bumper_reach) && convex_overlap(robot.left_view(), other))
        return true;
    const Vec2 right_center = 0.5 * (robot.bumper_right[0] + robot.bumper_right[1]);
    return bound_within(s, right_center, bumper_reach) && convex_overlap(robot.right_view(), other);
}

/// Whether the robot at `pose` overlaps (or touches) any shape of `world`.
inline bool robot_overlaps(const Pose& pose, const World& world) {
    const RobotShape robot = robot_shape(pose);
    const Vec2 r{robot_reach, robot_reach};
    bool overlap = false;
    world.for_each_shape_near(pose.position - r, pose.position + r, [&](int i) {
        const Shape& s = world.shapes()[static_cast<std::size_t>(i)];
        overlap = bound_within(s, pose.position, robot_reach) && robot_overlaps(robot, s);
        return !overlap;
    });
    return overlap;
}

/// The two bumper touch sensors (true = 1, in contact).
struct TouchReadings {
    bool left = false;   ///< left bumper
    bool right = false;  ///< right bumper
};

/// Touch sensors at `pose`: a bumper reads 1 while its capsule is within `tolerance` of a shape.
inline TouchReadings read_touch(const Pose& pose, const World& world,
                                double tolerance = contact_tolerance) {
    const RobotShape robot = robot_shape(pose);
    const Vec2 r{robot_reach + tolerance, robot_reach + tolerance};
    TouchReadings t;
    world.for_each_shape_near(pose.position - r, pose.position + r, [&](int i) {
        const Shape& s = world.shapes()[static_cast<std::size_t>(i)];
        if (!bound_within(s, pose.position, robot_reach + tolerance)) return true;
        const ConvexView other = s.convex();
        t.left = t.left || convex_overlap(robot.left_view(), other, tolerance);
        t.right = t.right || convex_overlap(robot.right_view(), other, tolerance);
        return !(t.left && t.right);
    });
    return t;
}

/// What a move did.
struct MoveResult {
    double fraction = 1.0;  ///< fraction of the step's motion carried out, in [0, 1]
    bool blocked = false;   ///< whether an obstacle or wall stopped the motion
};

/// Drives the robot for `seconds` at wheel speeds `w` from a non-overlapping `pose`.
///
/// The motion is the exact arc, a one-parameter family of poses p(s), s in [0, 1], checked at
/// samples no more than 0.5 mm of robot-point travel apart; at the first overlapping sample,
/// bisection on s finds the last free pose to within 0.5 um. If the arc is blocked there, the
/// rest of the step's motion is resolved by the `contact` model, each of its moves also stopped
/// at its last free pose:
///
/// - ContactModel::axes: three sliding moves, the remaining turn in place, then the remaining
///   displacement along x, then along y (arena axes), with friction when one axis is opposed;
/// - ContactModel::rigid: up to four rounds of: gather the contact points at the current pose,
///   resolve the remaining displacement against them (resolve_contacts: pushed out along each
///   normal, slid along each tangent with Coulomb friction `rigid_contact_friction`, in the
///   robot's mass metric), and move along the result in a straight line of poses. A round that
///   is stopped early (a new contact, or the curvature of a turn) leaves its unfinished part to
///   the next.
///
/// Either way the robot never overlaps. Its heading never turns further than commanded, nor its
/// origin: with `axes`; with `rigid`, a turn that a corner blocks may push the origin away by
/// as much as the corner would have swung (robot_reach times the turn). Allocation-free.
inline MoveResult move_robot(Pose& pose, WheelSpeeds w, const World& world,
                             double seconds = step_seconds,
                             ContactModel contact = ContactModel::axes) {
    const Pose start = pose;
    const Pose end = integrate(start, w, seconds);
    if (end == start) return {};
    // Broad phase: shapes near the box spanned by start and end (every sub-move stays in it)
    // plus the robot's reach.
    const double margin = robot_reach + 1e-6;
    const Vec2 lo{std::min(start.position.x, end.position.x) - margin,
                  std::min(start.position.y, end.position.y) - margin};
    const Vec2 hi{std::max(start.position.x, end.position.x) + margin,
                  std::max(start.position.y, end.position.y) + margin};
    constexpr int max_candidates = 64;
    std::array<int, max_candidates> candidates{};
    int candidate_count = 0;
    bool overflow = false;
    world.for_each_shape_near(lo, hi, [&](int i) {
        if (candidate_count == max_candidates) {
            overflow = true;
            return false;
        }
        candidates[static_cast<std::size_t>(candidate_count++)] = i;
        return true;
    });
    if (candidate_count == 0) {
        pose = end;
        return {};
    }
    // Calls visit(shape) for each candidate shape that may be within `reach` of the robot's
    // parts at pose p (all shapes near p when the candidate list overflowed).
    auto for_each_near = [&](const Pose& p, double reach, auto&& visit) {
        const Vec2 r{robot_reach + reach, robot_reach + reach};
        const Vec2 plo = p.position - r, phi = p.position + r;
        if (overflow) {
            world.for_each_shape_near(plo, phi, [&](int i) {
                const Shape& sh = world.shapes()[static_cast<std::size_t>(i)];
                return !bound_within(sh, p.position, robot_reach + reach) || visit(sh);
            });
            return;
        }
        for (int k = 0; k < candidate_count; ++k) {
            const Shape& sh = world.shapes()[static_cast<std::size_t>(candidates[k])];
            if (sh.hi.x < plo.x || sh.lo.x > phi.x || sh.hi.y < plo.y || sh.lo.y > phi.y ||
                !bound_within(sh, p.position, robot_reach + reach))
                continue;
            if (!visit(sh)) return;
        }
    };
    auto overlaps = [&](const Pose& p) {
        if (overflow) return robot_overlaps(p, world);
        const RobotShape robot = robot_shape(p);
        bool hit = false;
        for_each_near(p, 0.0, [&](const Shape& sh) {
            hit = robot_overlaps(robot, sh);
            return !hit;
        });
        return hit;
    };
    // Moves `pose` along path(s), s in [0, 1], whose robot points travel at most `travel`;
    // stops at the last free pose. Returns the fraction of the path carried out.
    constexpr double max_sample_travel = 0.0005;
    constexpr int bisection_steps = 10;  // 0.5 mm / 2^10: the contact pose to within 0.5 um
    auto advance = [&](auto path, double travel) {
        const int samples = std::max(1, static_cast<int>(std::ceil(travel / max_sample_travel)));
        double free_s = 0.0;
        for (int k = 1; k <= samples; ++k) {
            const double s = static_cast<double>(k) / samples;
            if (!overlaps(path(s))) {
                free_s = s;
                continue;
            }
            double blocked_s = s;
            for (int it = 0; it < bisection_steps; ++it) {
                const double mid = 0.5 * (free_s + blocked_s);
                (overlaps(path(mid)) ? blocked_s : free_s) = mid;
            }
            if (free_s > 0.0) pose = path(free_s);
            return free_s;
        }
        pose = path(1.0);
        return 1.0;
    };
    // Largest travel of any robot point: translation plus reach times rotation.
    const double arc_travel =
        length(end.position - start.position) + robot_reach * std::abs(end.yaw - start.yaw);
    const double arc =
        advance([&](double s) { return integrate(start, w, seconds * s); }, arc_travel);
    if (arc == 1.0) return {};
    if (contact == ContactModel::rigid) {
        // The rest of the arc, as a displacement from the contact pose.
        const Pose rest = integrate(pose, w, seconds * (1.0 - arc));
        Displacement remaining{rest.position.x - pose.position.x,
                               rest.position.y - pose.position.y, rest.yaw - pose.yaw};
        // What the origin may still travel: the rest's translation plus the swing of the
        // farthest point over the rest's turn (see below).
        double push_budget =
            std::hypot(remaining.x, remaining.y) + robot_reach * std::abs(remaining.yaw);
        ContactSet contacts;
        constexpr int rounds = 4;
        for (int round = 0; round < rounds; ++round) {
            contacts.clear();
            const RobotShape robot = robot_shape(pose);
            const std::array<ConvexView, 3> parts = {robot.body_view(), robot.left_view(),
                                                     robot.right_view()};
            for_each_near(pose, rigid_contact_reach, [&](const Shape& sh) {
                for (const ConvexView& part : parts)
                    add_contacts(part, sh.convex(), pose.position, rigid_contact_reach, contacts);
                return true;
            });
            Displacement move = resolve_contacts(remaining, contacts, rigid_contact_friction,
                                                 rigid_turn_resistance);
            // A blocked turn pushes the origin at most as far as the farthest point would have
            // swung, over all rounds. Where the solve asks for more (wedged between contacts on
            // both sides, where it is the turn that must give way, and a stiff turn resistance
            // makes the solve trade a large push for a small loss of turn), the move is scaled
            // down to what is left of that; the advance below then stops it at its last free
            // pose.
            const double push = std::hypot(move.x, move.y);
            if (push > push_budget) {
                const double f = push_budget / push;
                move = {f * move.x, f * move.y, f * move.yaw};
            }
            const double travel = std::abs(move.x) + std::abs(move.y) +
                                  robot_reach * std::abs(move.yaw);
            if (travel < 1e-9) break;  // below the 0.5 um the contact pose is known to
            const Pose from = pose;
            const double done = advance(
                [&](double s) {
                    return Pose{{from.position.x + s * move.x, from.position.y + s * move.y},
                                from.yaw + s * move.yaw};
                },
                travel);
            if (done == 1.0) break;
            push_budget = std::max(0.0, push_budget - done * std::hypot(move.x, move.y));
            remaining = {(1.0 - done) * move.x, (1.0 - done) * move.y, (1.0 - done) * move.yaw};
        }
        return {arc, true};
    }
    // ContactModel::axes. Slide: the remaining turn, then the remaining x and y displacement.
    const Pose contact_pose = pose;
    advance(
        [&](double s) {
            return Pose{contact_pose.position,
                        contact_pose.yaw + s * (end.yaw - contact_pose.yaw)};
        },
        robot_reach * std::abs(end.yaw - contact_pose.yaw));
    // The remaining displacement, split along the arena axes. When only one axis is opposed
    // (its move alone overlaps), Coulomb friction with coefficient `contact_friction` eats up
    // |opposed| * mu of the free component, so a robot pushing a wall head-on or at a steep
    // angle stays put and only a glancing push slides. Both axes free: slide x then y.
    const Pose turned = pose;
    double dx = end.position.x - turned.position.x, dy = end.position.y - turned.position.y;
    const auto shifted = [&](double sx, double sy) {
        return Pose{{turned.position.x + sx, turned.position.y + sy}, turned.yaw};
    };
    const bool x_free = dx == 0.0 || !overlaps(shifted(dx, 0.0));
    const bool y_free = dy == 0.0 || !overlaps(shifted(0.0, dy));
    const auto rub = [](double free, double opposed) {
        const double left = std::max(0.0, std::abs(free) - contact_friction * std::abs(opposed));
        return std::copysign(left, free);
    };
    if (x_free && !y_free) {
        dx = rub(dx, dy);
        dy = 0.0;
    } else if (y_free && !x_free) {
        dy = rub(dy, dx);
        dx = 0.0;
    }
    if (dx != 0.0)
        advance([&](double s) { return shifted(s * dx, 0.0); }, std::abs(dx));
    const Pose slid = pose;
    if (dy != 0.0)
        advance([&](double s) { return Pose{{slid.position.x, slid.position.y + s * dy}, slid.yaw}; },
                std::abs(dy));
    return {arc, true};
}

/// Sonar lookup table: distance (m) -> value (cm) and noise fraction (Webots' third column).
struct SonarTableRow {
    double distance;        ///< metres
    double value;           ///< reading (cm)
    double noise_fraction;  ///< noise standard deviation as a fraction of the value
};

/// The sonars' lookup table as configured by the authors.
inline constexpr std::array<SonarTableRow, 5> sonar_table = {{{0.015, 0.0, 0.0},
                                                              {0.25, 25.0, 0.025},
                                                              {0.5, 50.0, 0.025},
                                                              {0.75, 75.0, 0.025},
                                                              {1.0, 100.0, 0.0}}};

/// A column of the sonar table (`&SonarTableRow::value` or `::noise_fraction`) at `distance`
/// (m): interpolated linearly, held at its end values outside the table.
inline double sonar_table_at(double distance, double SonarTableRow::*column) {
    if (distance <= sonar_table.front().distance) return sonar_table.front().*column;
    for (std::size_t k = 1; k < sonar_table.size(); ++k) {
        if (distance <= sonar_table[k].distance) {
            const SonarTableRow &a = sonar_table[k - 1], &b = sonar_table[k];
            const double f = (distance - a.distance) / (b.distance - a.distance);
            return a.*column + f * (b.*column - a.*column);
        }
    }
    return sonar_table.back().*column;
}

/// Noise-free sonar value (cm) for an echo at `distance` (m).
inline double sonar_value(double distance) {
    return sonar_table_at(distance, &SonarTableRow::value);
}

/// The echo distance (m) a noise-free sonar value (cm) stands for: the lookup table read
/// backwards (its values increase strictly), held at its ends outside it. A value of 100 means
/// "no echo" to the sensor, not "an echo at 1 m"; telling the two apart is the caller's job.
inline double sonar_distance(double value) {
    if (value <= sonar_table.front().value) return sonar_table.front().distance;
    for (std::size_t k = 1; k < sonar_table.size(); ++k) {
        if (value <= sonar_table[k].value) {
            const SonarTableRow &a = sonar_table[k - 1], &b = sonar_table[k];
            const double f = (value - a.value) / (b.value - a.value);
            return a.distance + f * (b.distance - a.distance);
        }
    }
    return sonar_table.back().distance;
}

/// Noise standard deviation, as a fraction of the value, at `distance` (m), interpolated along
/// the table like the value.
inline double sonar_noise_fraction(double distance) {
    return sonar_table_at(distance, &SonarTableRow::noise_fraction);
}

/// What one sonar saw, for rendering and tests.
struct SonarEcho {
    double distance = 0.0;  ///< echo distance (m) of its nearest echoing ray; inf = no echo
    bool echo = false;      ///< whether any ray returned an echo within range
};

/// The 13 sonars with their ray directions precomputed in the robot frame.
class SonarArray {
  public:
    /// Precomputes the 13 x 4 ray directions.
    SonarArray() {
        for (int i = 0; i < sonar_count; ++i) {
            for (int j = 0; j < sonar_rays; ++j) {
                const double offset = -0.5 * sonar_aperture + sonar_aperture * j / (sonar_rays - 1);
                directions_[static_cast<std::size_t>(i * sonar_rays + j)] =
                    unit(sonar_yaw(i) + offset);
            }
            axes_[static_cast<std::size_t>(i)] = unit(sonar_yaw(i));
        }
    }

    /// Ray `j` of sonar `i` as a unit vector in the robot frame.
    Vec2 ray_direction(int i, int j) const {
        return directions_[static_cast<std::size_t>(i * sonar_rays + j)];
    }

    /// Reads all 13 sonars at `pose`: value from the table, plus Gaussian noise of standard
    /// deviation fraction(distance) x value when `noise` is not null, clipped to [0, 100]; no
    /// echo reads 100. `echoes`, when not null, receives each sonar's echo.
    ///
    /// A sonar's echo is the nearest of its rays that meets a surface within range at an
    /// incidence of at most 22.5 degrees; a ray that meets its first surface more obliquely is
    /// lost (not reflected on to something else). Broad phase: the shapes within range of the
    /// sensors are gathered once from the grid cells; per sonar, only those whose bounding circle
    /// meets the sonar's 0.1 rad cone are cast against its four rays.
    void read(const Pose& pose, const World& world, SonarReadings& readings, Rng* noise,
              std::array<SonarEcho, sonar_count>* echoes = nullptr) const {
        const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
        const Vec2 origin = pose.position + rotate(sonar_origin, c, s);
        const std::vector<Shape>& shapes = world.shapes();

        // Shapes within range of the sensor origin.
        constexpr int max_candidates = 128;
        std::array<const Shape*, max_candidates> candidates{};
        int count = 0;
        bool overflow = false;
        const Vec2 r{sonar_range, sonar_range};
        world.for_each_shape_near(origin - r, origin + r, [&](int i) {
            const Shape& sh = shapes[static_cast<std::size_t>(i)];
            if (!bound_within(sh, origin, sonar_range)) return true;
            if (sh.kind == ShapeKind::segment && distance_to(sh, origin) > sonar_range) return true;
            if (count == max_candidates) {
                overflow = true;
                return false;
            }
            candidates[static_cast<std::size_t>(count++)] = &sh;
            return true;
        });

        const double half_aperture = 0.5 * sonar_aperture;
        const double cone_cos = std::cos(half_aperture), cone_sin = std::sin(half_aperture);
        for (int i = 0; i < sonar_count; ++i) {
            std::array<Vec2, sonar_rays> dirs{};
            std::array<RayHit, sonar_rays> hits{};
            for (int j = 0; j < sonar_rays; ++j)
                dirs[static_cast<std::size_t>(j)] = rotate(ray_direction(i, j), c, s);
            if (overflow) {
                for (int j = 0; j < sonar_rays; ++j)
                    hits[static_cast<std::size_t>(j)] =
                        world.raycast(origin, dirs[static_cast<std::size_t>(j)], sonar_range);
            } else {
                const Vec2 axis = rotate(axes_[static_cast<std::size_t>(i)], c, s);
                for (int k = 0; k < count; ++k) {
                    const Shape& sh = *candidates[static_cast<std::size_t>(k)];
                    // Bounding circle against the cone: some ray within the half aperture of
                    // the axis passes within r of the centre only if the ray along the cone
                    // edge nearer the centre does, i.e. across cos - |along| sin <= r (for a
                    // centre behind the origin the half-line is farther still: conservative).
                    const Vec2 rel = sh.center - origin;
                    const double along = dot(rel, axis);
                    const double across = std::abs(cross(axis, rel));
                    if (along < -sh.bound_radius ||
                        across * cone_cos - std::abs(along) * cone_sin > sh.bound_radius)
                        continue;
                    for (int j = 0; j < sonar_rays; ++j)
                        raycast(sh, origin, dirs[static_cast<std::size_t>(j)], sonar_range,
                                hits[static_cast<std::size_t>(j)]);
                }
            }
            double nearest = std::numeric_limits<double>::infinity();
            for (int j = 0; j < sonar_rays; ++j) {
                const RayHit& h = hits[static_cast<std::size_t>(j)];
                if (!h.hit() ||
                    -dot(dirs[static_cast<std::size_t>(j)], h.normal) < min_cos_incidence_)
                    continue;
                nearest = std::min(nearest, h.distance);
            }
            SonarEcho e;
            e.distance = nearest;
            e.echo = nearest <= sonar_range;
            if (echoes) (*echoes)[static_cast<std::size_t>(i)] = e;
            double value = sonar_max_reading;
            if (e.echo) {
                value = sonar_value(e.distance);
                if (noise) {
                    const double fraction = sonar_noise_fraction(e.distance);
                    if (fraction > 0.0) value += noise->normal() * fraction * value;
                }
                value = std::clamp(value, 0.0, static_cast<double>(sonar_max_reading));
            }
            readings[static_cast<std::size_t>(i)] = static_cast<float>(value);
        }
    }

  private:
    std::array<Vec2, sonar_count * sonar_rays> directions_{};
    std::array<Vec2, sonar_count> axes_{};
    double min_cos_incidence_ = std::cos(sonar_max_incidence);
};

}  // namespace maskrl::envs::nav
