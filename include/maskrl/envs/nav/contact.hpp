#pragma once
/// \file
/// Rigid contact for the kinematic robot model: the contact points between the robot's
/// collision shapes and a static shape (each with the normal along which the shape pushes), and
/// a small solver that turns a commanded planar displacement (dx, dy, dyaw) into one the
/// contacts allow, with Coulomb friction at each contact.
///
/// The solver treats the rest of a blocked control step as one velocity-level time step of a
/// rigid body, as physics engines do: the commanded displacement is what the wheels would do
/// without obstacles; each contact i may push along its normal n_i (impulse lambda_n >= 0) until
/// its point no longer moves into the obstacle, and resist sliding along its tangent t_i with
/// an impulse |lambda_t| <= mu lambda_n. The impulses are found by projected Gauss-Seidel over
/// the contacts (sequential impulses), a fixed number of sweeps, so the result is deterministic
/// and nothing is allocated. Displacements and impulses are weighted by a mass matrix
/// diag(m, m, m rho^2), rho a radius of gyration about the wheel axle: the larger rho, the more
/// a push at a corner moves the body away rather than turning it.

#include <algorithm>
#include <array>
#include <cmath>

#include "maskrl/envs/nav/geometry.hpp"

namespace maskrl::envs::nav {

/// One point where the robot touches (or nearly touches) a static shape.
struct ContactPoint {
    Vec2 normal;       ///< unit normal, from the shape towards the robot
    Vec2 arm;          ///< contact point on the robot minus the robot's origin (arena frame)
    double gap = 0.0;  ///< distance between the two surfaces there (m), >= 0 up to rounding
};

/// A planar rigid-body displacement: translation of the robot's origin and turn (rad).
struct Displacement {
    double x = 0.0;    ///< along the arena's x (m)
    double y = 0.0;    ///< along the arena's y (m)
    double yaw = 0.0;  ///< counter-clockwise (rad)
};

/// Up to `capacity` contact points, stored in place.
class ContactSet {
  public:
    /// Contacts kept at most; further ones are dropped (the motion after them is still checked
    /// for overlap, so a dropped contact can only stop the robot early, never let it through).
    static constexpr int capacity = 16;

    /// Adds a contact unless the set is full.
    void add(const ContactPoint& c) {
        if (size_ < capacity) points_[static_cast<std::size_t>(size_++)] = c;
    }
    /// Number of contacts.
    int size() const { return size_; }
    /// Contact `i`.
    const ContactPoint& operator[](int i) const { return points_[static_cast<std::size_t>(i)]; }
    /// Removes all contacts.
    void clear() { size_ = 0; }

  private:
    std::array<ContactPoint, capacity> points_{};
    int size_ = 0;
};

/// Adds to `out` every contact between the robot part `part` and the static shape `shape` whose
/// surfaces are within `within` (m) of each other. `origin` is the robot's origin (for the arms).
///
/// Two disjoint convex sets are closest at a vertex of one and an edge of the other, so each
/// vertex of either set is paired with each edge of the other; a pair within reach is a
/// contact at the vertex (or at its nearest point on the edge), its normal along the line that
/// joins them. A face lying flat on a face gives its two end vertices, so the pair of contacts
/// also stops the turn that would press one end in. Where the two points coincide to rounding
/// (surfaces exactly touching, no rounding radius) the normal is the edge's, turned towards the
/// robot's origin.
inline void add_contacts(ConvexView part, ConvexView shape, Vec2 origin, double within,
                         ContactSet& out) {
    const double radii = part.radius + shape.radius;
    for (int pass = 0; pass < 2; ++pass) {
        const bool vertex_on_robot = pass == 0;
        const ConvexView& from = vertex_on_robot ? part : shape;
        const ConvexView& to = vertex_on_robot ? shape : part;
        for (int i = 0; i < from.count; ++i) {
            const Vec2 v = from.vertices[i];
            for (int j = 0; j < detail::edge_count(to.count); ++j) {
                Vec2 a, b;
                detail::edge(to.vertices, to.count, j, a, b);
                const Vec2 ab = b - a;
                const double len2 = length_squared(ab);
                const double t = len2 > 0.0 ? std::clamp(dot(v - a, ab) / len2, 0.0, 1.0) : 0.0;
                const Vec2 on_edge = a + t * ab;
                // robot_core: the nearest point of the robot part's core (before rounding).
                const Vec2 robot_core = vertex_on_robot ? v : on_edge;
                const Vec2 shape_core = vertex_on_robot ? on_edge : v;
                const Vec2 between = robot_core - shape_core;
                const double core_distance = length(between);
                const double gap = core_distance - radii;
                if (gap > within) continue;
                Vec2 n;
                if (core_distance > 1e-12) {
                    n = (1.0 / core_distance) * between;
                } else if (len2 > 0.0) {
                    n = (1.0 / std::sqrt(len2)) * perp(ab);
                    if (dot(n, origin - shape_core) < 0.0) n = -n;
                } else {
                    continue;  // two coincident points: no direction to push along
                }
                out.add({n, robot_core - part.radius * n - origin, std::max(0.0, gap)});
            }
        }
    }
}

/// The displacement closest to `commanded` (in the mass metric) that moves no contact point of
/// `contacts` into its shape, less what Coulomb friction with coefficient `friction` takes off
/// the sliding; `gyration_radius` (m) weighs a turn against a translation (see the file comment).
///
/// The constraints are linear in the displacement, but a turn carries a contact point along an
/// arc: turning by dyaw with the translation spread evenly over it moves a point at distance
/// |arm| from the origin inwards by up to |arm| dyaw^2 / 2 off its tangent. So contact i must
/// open by b_i = 0.75 |arm_i| dyaw^2 - gap_i (half as much again, less its gap): with it the
/// whole straight-line move in (x, y, yaw) stays clear of the contact, without it a turn against
/// a corner stops almost at once.
/// Projected Gauss-Seidel, `sweeps` passes over the contacts (early exit once no impulse
/// changes by more than 1e-15 of the command's size).
inline Displacement resolve_contacts(Displacement commanded, const ContactSet& contacts,
                                     double friction, double gyration_radius, int sweeps = 32) {
    if (contacts.size() == 0) return commanded;
    const double inv_inertia = 1.0 / (gyration_radius * gyration_radius);  // per unit mass
    struct Row {
        Vec2 direction;      // n or t
        double lever = 0.0;  // cross(arm, direction): d_point_velocity_d_turn along direction
        double inv_k = 0.0;  // 1 / (J M^-1 J^T)
        double bias = 0.0;   // the least J q allowed (normal rows), 0 for tangents
    };
    std::array<Row, ContactSet::capacity> normal_rows{}, tangent_rows{};
    std::array<double, ContactSet::capacity> normal_impulse{}, tangent_impulse{};
    const auto make_row = [&](Vec2 direction, Vec2 arm) {
        Row r;
        r.direction = direction;
        r.lever = cross(arm, direction);
        r.inv_k = 1.0 / (1.0 + r.lever * r.lever * inv_inertia);
        return r;
    };
    for (int i = 0; i < contacts.size(); ++i) {
        const ContactPoint& c = contacts[i];
        normal_rows[static_cast<std::size_t>(i)] = make_row(c.normal, c.arm);
        normal_rows[static_cast<std::size_t>(i)].bias =
            0.75 * length(c.arm) * commanded.yaw * commanded.yaw - c.gap;
        tangent_rows[static_cast<std::size_t>(i)] = make_row(perp(c.normal), c.arm);
    }
    Displacement q = commanded;
    // Velocity of the contact point along a row's direction: J q = d . (v + yaw perp(arm)).
    const auto along = [&](const Row& r) {
        return r.direction.x * q.x + r.direction.y * q.y + r.lever * q.yaw;
    };
    // q += M^-1 J^T delta (per unit mass).
    const auto apply = [&](const Row& r, double delta) {
        q.x += r.direction.x * delta;
        q.y += r.direction.y * delta;
        q.yaw += r.lever * inv_inertia * delta;
    };
    const double scale =
        std::abs(commanded.x) + std::abs(commanded.y) + gyration_radius * std::abs(commanded.yaw);
    for (int sweep = 0; sweep < sweeps; ++sweep) {
        double largest_change = 0.0;
        for (int i = 0; i < contacts.size(); ++i) {
            const auto k = static_cast<std::size_t>(i);
            // Normal: push until the point opens by its bias (lambda_n >= 0).
            const Row& n = normal_rows[k];
            const double new_normal =
                std::max(0.0, normal_impulse[k] + (n.bias - along(n)) * n.inv_k);
            const double d_normal = new_normal - normal_impulse[k];
            apply(n, d_normal);
            normal_impulse[k] = new_normal;
            // Tangent: stop the sliding, within the friction cone |lambda_t| <= mu lambda_n.
            const Row& t = tangent_rows[k];
            const double bound = friction * normal_impulse[k];
            const double new_tangent =
                std::clamp(tangent_impulse[k] - along(t) * t.inv_k, -bound, bound);
            const double d_tangent = new_tangent - tangent_impulse[k];
            apply(t, d_tangent);
            tangent_impulse[k] = new_tangent;
            largest_change = std::max({largest_change, std::abs(d_normal), std::abs(d_tangent)});
        }
        if (largest_change <= 1e-15 * scale) break;
    }
    return q;
}

}  // namespace maskrl::envs::nav
