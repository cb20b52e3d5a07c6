#pragma once
/// \file
/// 2-D geometry of the navigation task: vectors, the static shapes obstacles are made of
/// (rotated rectangles, circles, wall segments), ray casts that return the hit distance and the
/// surface normal, overlap and distance tests between convex shapes (with an optional rounding
/// radius, which turns a segment into a capsule), and a broad phase over the task's 7 x 7 grid
/// of 0.5 m cells so that neither a ray nor the robot is tested against every shape.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <vector>

namespace maskrl::envs::nav {

/// A 2-D vector or point (metres).
struct Vec2 {
    double x = 0.0;  ///< x coordinate (arena: towards +x wall; robot frame: forward)
    double y = 0.0;  ///< y coordinate (arena: towards +y wall, row 0; robot frame: left)

    /// Component-wise sum.
    friend constexpr Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
    /// Component-wise difference.
    friend constexpr Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
    /// Negation.
    friend constexpr Vec2 operator-(Vec2 a) { return {-a.x, -a.y}; }
    /// Scaling.
    friend constexpr Vec2 operator*(double s, Vec2 a) { return {s * a.x, s * a.y}; }
    /// Scaling.
    friend constexpr Vec2 operator*(Vec2 a, double s) { return {s * a.x, s * a.y}; }
    /// Exact equality (for tests and reproducibility checks).
    constexpr bool operator==(const Vec2&) const = default;
};

/// Dot product.
constexpr double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
/// z component of the 3-D cross product: > 0 when b is counter-clockwise from a.
constexpr double cross(Vec2 a, Vec2 b) { return a.x * b.y - a.y * b.x; }
/// Squared length.
constexpr double length_squared(Vec2 a) { return dot(a, a); }
/// Length.
inline double length(Vec2 a) { return std::sqrt(dot(a, a)); }
/// The vector turned by +90 degrees.
constexpr Vec2 perp(Vec2 a) { return {-a.y, a.x}; }
/// `a` turned counter-clockwise by the angle whose cosine and sine are `c`, `s`.
constexpr Vec2 rotate(Vec2 a, double c, double s) { return {c * a.x - s * a.y, s * a.x + c * a.y}; }
/// `a` turned counter-clockwise by `angle` radians.
inline Vec2 rotate(Vec2 a, double angle) { return rotate(a, std::cos(angle), std::sin(angle)); }
/// The unit vector at `angle` radians from +x.
inline Vec2 unit(double angle) { return {std::cos(angle), std::sin(angle)}; }

/// `angle` wrapped into [-pi, pi).
inline double wrap_angle(double angle) {
    constexpr double two_pi = 2.0 * std::numbers::pi;
    angle = std::fmod(angle + std::numbers::pi, two_pi);
    if (angle < 0.0) angle += two_pi;
    return angle - std::numbers::pi;
}

/// Squared distance from point `p` to the segment [a, b] (a point when a == b).
constexpr double point_segment_distance_squared(Vec2 p, Vec2 a, Vec2 b) {
    const Vec2 ab = b - a;
    const double len2 = length_squared(ab);
    double t = len2 > 0.0 ? dot(p - a, ab) / len2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    return length_squared(p - (a + t * ab));
}

/// Whether the closed segments [a, b] and [c, d] share a point (touching counts).
constexpr bool segments_intersect(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    const double d1 = cross(b - a, c - a), d2 = cross(b - a, d - a);
    const double d3 = cross(d - c, a - c), d4 = cross(d - c, b - c);
    if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0)))
        return true;
    // Collinear or touching cases: a zero orientation and the point lies within the other's box.
    auto on_segment = [](Vec2 p, Vec2 q, Vec2 r) {  // r on [p, q], given collinear
        return std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) &&
               std::min(p.y, q.y) <= r.y && r.y <= std::max(p.y, q.y);
    };
    return (d1 == 0 && on_segment(a, b, c)) || (d2 == 0 && on_segment(a, b, d)) ||
           (d3 == 0 && on_segment(c, d, a)) || (d4 == 0 && on_segment(c, d, b));
}

/// A convex point set given by up to four vertices: 1 = a point, 2 = a segment, 3 or 4 = a
/// polygon listed counter-clockwise. With a rounding `radius` a point becomes a disc and a
/// segment a capsule. It is a view: it does not own the vertices.
struct ConvexView {
    const Vec2* vertices = nullptr;  ///< the vertices (counter-clockwise for polygons)
    int count = 0;                   ///< number of vertices, 1..4
    double radius = 0.0;             ///< rounding radius added around the point set
};

namespace detail {

/// Whether `p` lies in the closed convex polygon `v[0..n)` (n >= 3, counter-clockwise).
constexpr bool point_in_polygon(Vec2 p, const Vec2* v, int n) {
    for (int i = 0; i < n; ++i) {
        if (cross(v[(i + 1) % n] - v[i], p - v[i]) < 0.0) return false;
    }
    return true;
}

/// Edge `i` of a vertex set of `n` vertices (a point has one degenerate edge, a segment one).
constexpr void edge(const Vec2* v, int n, int i, Vec2& a, Vec2& b) {
    a = v[i];
    b = n == 1 ? v[0] : v[(i + 1) % n];
}

/// Number of edges of a vertex set of `n` vertices.
constexpr int edge_count(int n) { return n <= 2 ? 1 : n; }

}  // namespace detail

/// Whether the two convex point sets (radii ignored) share a point (touching counts).
constexpr bool convex_intersect(ConvexView a, ConvexView b) {
    if (b.count >= 3) {
        for (int i = 0; i < a.count; ++i)
            if (detail::point_in_polygon(a.vertices[i], b.vertices, b.count)) return true;
    }
    if (a.count >= 3) {
        for (int i = 0; i < b.count; ++i)
            if (detail::point_in_polygon(b.vertices[i], a.vertices, a.count)) return true;
    }
    if (a.count >= 2 && b.count >= 2) {
        for (int i = 0; i < detail::edge_count(a.count); ++i) {
            Vec2 p, q;
            detail::edge(a.vertices, a.count, i, p, q);
            for (int j = 0; j < detail::edge_count(b.count); ++j) {
                Vec2 r, s;
                detail::edge(b.vertices, b.count, j, r, s);
                if (segments_intersect(p, q, r, s)) return true;
            }
        }
    }
    return false;
}

/// Distance between the two convex point sets, radii ignored (0 when they intersect). For
/// disjoint convex sets the closest pair always involves a vertex of one and an edge of the
/// other, so vertex-to-edge distances suffice.
inline double convex_distance(ConvexView a, ConvexView b) {
    if (convex_intersect(a, b)) return 0.0;
    double best = std::numeric_limits<double>::infinity();
    for (int pass = 0; pass < 2; ++pass) {
        const ConvexView& from = pass == 0 ? a : b;
        const ConvexView& to = pass == 0 ? b : a;
        for (int i = 0; i < from.count; ++i) {
            for (int j = 0; j < detail::edge_count(to.count); ++j) {
                Vec2 p, q;
                detail::edge(to.vertices, to.count, j, p, q);
                best = std::min(best, point_segment_distance_squared(from.vertices[i], p, q));
            }
        }
    }
    return std::sqrt(best);
}

/// Whether the two rounded convex sets overlap or touch, or come within `tolerance` of each
/// other: distance(cores) <= a.radius + b.radius + tolerance.
inline bool convex_overlap(ConvexView a, ConvexView b, double tolerance = 0.0) {
    if (convex_intersect(a, b)) return true;
    const double reach = a.radius + b.radius + tolerance;
    if (reach <= 0.0) return false;
    return convex_distance(a, b) <= reach;
}

/// What a static shape is.
enum class ShapeKind : std::uint8_t { rectangle, circle, segment };

/// A static shape of the world: a rotated rectangle, a circle or a wall segment. Obstacles are
/// made of one or more shapes (a chair of four legs).
struct Shape {
    ShapeKind kind = ShapeKind::rectangle;  ///< which of the three
    Vec2 center;                            ///< centre (segment: midpoint)
    Vec2 axis{1.0, 0.0};  ///< rectangle: unit local x axis; segment: unit direction
    Vec2 half;            ///< rectangle: half extents along local x, y; segment: (half length, 0)
    double radius = 0.0;  ///< circle radius; 0 for the others
    std::array<Vec2, 4> vertices{};  ///< rectangle corners (counter-clockwise), segment ends,
                                     ///< or the circle's centre
    int vertex_count = 0;            ///< 4, 2 or 1
    Vec2 lo;                         ///< lower corner of the axis-aligned bounding box
    Vec2 hi;                         ///< upper corner of the axis-aligned bounding box
    double bound_radius = 0.0;       ///< radius of a circle about `center` holding the shape

    /// The shape as a convex view (for overlap and distance tests).
    ConvexView convex() const { return {vertices.data(), vertex_count, radius}; }
};

/// A rectangle centred at `center`, `size_x` long along its local x axis and `size_y` along
/// its local y axis, turned by `yaw`.
inline Shape make_rectangle(Vec2 center, double size_x, double size_y, double yaw) {
    Shape s;
    s.kind = ShapeKind::rectangle;
    s.center = center;
    s.axis = unit(yaw);
    s.half = {0.5 * size_x, 0.5 * size_y};
    const Vec2 u = s.half.x * s.axis, v = s.half.y * perp(s.axis);
    s.vertices = {center - u - v, center + u - v, center + u + v, center - u + v};
    s.vertex_count = 4;
    const double ex = std::abs(u.x) + std::abs(v.x), ey = std::abs(u.y) + std::abs(v.y);
    s.lo = {center.x - ex, center.y - ey};
    s.hi = {center.x + ex, center.y + ey};
    s.bound_radius = length(s.half);
    return s;
}

/// A circle (a jar).
inline Shape make_circle(Vec2 center, double radius) {
    Shape s;
    s.kind = ShapeKind::circle;
    s.center = center;
    s.radius = radius;
    s.vertices[0] = center;
    s.vertex_count = 1;
    s.lo = {center.x - radius, center.y - radius};
    s.hi = {center.x + radius, center.y + radius};
    s.bound_radius = radius;
    return s;
}

/// A thin wall from `a` to `b` (zero thickness: it blocks rays and the robot all the same).
inline Shape make_segment(Vec2 a, Vec2 b) {
    Shape s;
    s.kind = ShapeKind::segment;
    s.center = 0.5 * (a + b);
    const double len = length(b - a);
    s.axis = (1.0 / len) * (b - a);
    s.half = {0.5 * len, 0.0};
    s.vertices[0] = a;
    s.vertices[1] = b;
    s.vertex_count = 2;
    s.lo = {std::min(a.x, b.x), std::min(a.y, b.y)};
    s.hi = {std::max(a.x, b.x), std::max(a.y, b.y)};
    s.bound_radius = 0.5 * len;
    return s;
}

/// Whether the shape's bounding circle comes within `reach` of point `p` (a cheap reject test).
inline bool bound_within(const Shape& s, Vec2 p, double reach) {
    const double r = s.bound_radius + reach;
    return length_squared(s.center - p) <= r * r;
}

/// Distance from `p` to the shape (0 inside), ignoring nothing: exact for all three kinds.
inline double distance_to(const Shape& s, Vec2 p) {
    const ConvexView point{&p, 1, 0.0};
    return std::max(0.0, convex_distance(point, s.convex()) - s.radius);
}

/// Where a ray met a surface.
struct RayHit {
    double distance = std::numeric_limits<double>::infinity();  ///< along the ray; inf = miss
    Vec2 normal;  ///< unit outward surface normal at the hit, facing the ray's origin

    /// Whether the ray met anything.
    bool hit() const { return distance < std::numeric_limits<double>::infinity(); }
};

/// Casts the ray `origin + t * direction` (`direction` a unit vector), 0 <= t <= max_distance,
/// against one shape; updates `best` if the shape is met nearer than `best.distance`. A ray that
/// starts inside a shape does not see it (the robot never overlaps a shape).
inline bool raycast(const Shape& s, Vec2 origin, Vec2 direction, double max_distance,
                    RayHit& best) {
    const double limit = std::min(max_distance, best.distance);
    switch (s.kind) {
        case ShapeKind::rectangle: {
            // Slab test in the rectangle's frame.
            const Vec2 v = perp(s.axis);
            const Vec2 rel = origin - s.center;
            const double o[2] = {dot(rel, s.axis), dot(rel, v)};
            const double d[2] = {dot(direction, s.axis), dot(direction, v)};
            const double h[2] = {s.half.x, s.half.y};
            double t_near = -std::numeric_limits<double>::infinity();
            double t_far = std::numeric_limits<double>::infinity();
            int near_axis = 0;
            double near_sign = 0.0;
            for (int i = 0; i < 2; ++i) {
                if (d[i] == 0.0) {
                    if (std::abs(o[i]) > h[i]) return false;
                    continue;
                }
                const double inv = 1.0 / d[i];
                double t0 = (-h[i] - o[i]) * inv, t1 = (h[i] - o[i]) * inv;
                double sign = -1.0;  // entering through the -h face
                if (t0 > t1) {
                    std::swap(t0, t1);
                    sign = 1.0;
                }
                if (t0 > t_near) {
                    t_near = t0;
                    near_axis = i;
                    near_sign = sign;
                }
                t_far = std::min(t_far, t1);
            }
            if (t_near > t_far || t_near < 0.0 || t_near > limit) return false;
            best.distance = t_near;
            best.normal = near_sign * (near_axis == 0 ? s.axis : v);
            return true;
        }
        case ShapeKind::circle: {
            const Vec2 oc = origin - s.center;
            const double b = dot(oc, direction);
            const double c = dot(oc, oc) - s.radius * s.radius;
            if (c < 0.0) return false;  // inside
            const double disc = b * b - c;
            if (disc < 0.0) return false;
            const double t = -b - std::sqrt(disc);
            if (t < 0.0 || t > limit) return false;
            best.distance = t;
            best.normal = (1.0 / s.radius) * (origin + t * direction - s.center);
            return true;
        }
        case ShapeKind::segment: {
            const Vec2 a = s.vertices[0];
            const Vec2 e = s.vertices[1] - a;
            const double denom = cross(direction, e);
            if (denom == 0.0) return false;  // parallel: a thin wall seen edge-on is invisible
            const Vec2 ao = a - origin;
            const double t = cross(ao, e) / denom;
            const double u = cross(ao, direction) / denom;
            if (t < 0.0 || t > limit || u < 0.0 || u > 1.0) return false;
            Vec2 n = perp(s.axis);
            if (dot(n, direction) > 0.0) n = -n;
            best.distance = t;
            best.normal = n;
            return true;
        }
    }
    return false;
}

/// The task's planning grid and broad phase: 7 x 7 cells of 0.5 m, cell (col, row) centred at
/// x = -1.5 + 0.5 col, y = 1.5 - 0.5 row. For the broad phase the outer cells extend to infinity
/// so that the 5 cm strip between the grid and the arena walls belongs to them.
struct Grid {
    static constexpr int size = 7;             ///< cells per side
    static constexpr int cell_total = 49;      ///< cells in all
    static constexpr double cell_size = 0.5;   ///< side of a cell (m)
    static constexpr double origin_x = -1.75;  ///< x of the left edge of column 0
    static constexpr double origin_y = 1.75;   ///< y of the top edge of row 0

    /// Centre of cell (col, row).
    static constexpr Vec2 center(int col, int row) { return {-1.5 + 0.5 * col, 1.5 - 0.5 * row}; }
    /// Column holding x (clamped to the grid).
    static int col_of(double x) {
        return std::clamp(static_cast<int>(std::floor((x - origin_x) / cell_size)), 0, size - 1);
    }
    /// Row holding y (clamped to the grid).
    static int row_of(double y) {
        return std::clamp(static_cast<int>(std::floor((origin_y - y) / cell_size)), 0, size - 1);
    }
    /// Flat index of cell (col, row).
    static constexpr int index(int col, int row) { return row * size + col; }
};

/// The static world: a list of shapes and, per grid cell, the shapes whose bounding boxes
/// overlap the cell (compressed rows: `cell_start_[c] .. cell_start_[c + 1]` in `cell_items_`).
/// Building allocates (once per map, reusing capacity); queries never allocate.
class World {
  public:
    /// An empty world (no shapes).
    World() { cell_start_.fill(0); }

    /// Replaces the shapes and rebuilds the broad phase.
    void assign(const std::vector<Shape>& shapes) {
        shapes_ = shapes;
        rebuild();
    }

    /// Removes every shape (keeps the capacity).
    void clear() {
        shapes_.clear();
        rebuild();
    }

    /// Adds one shape; call `rebuild()` once after the last one.
    void add(const Shape& shape) { shapes_.push_back(shape); }

    /// Recomputes the per-cell shape lists from the shapes.
    void rebuild() {
        std::array<int, Grid::cell_total> counts{};
        for_each_cell_pair([&](int cell, int) { ++counts[cell]; });
        cell_start_[0] = 0;
        for (int c = 0; c < Grid::cell_total; ++c) cell_start_[c + 1] = cell_start_[c] + counts[c];
        cell_items_.resize(static_cast<std::size_t>(cell_start_[Grid::cell_total]));
        std::array<int, Grid::cell_total> fill{};
        for_each_cell_pair([&](int cell, int shape) {
            cell_items_[static_cast<std::size_t>(cell_start_[cell] + fill[cell]++)] = shape;
        });
    }

    /// The shapes.
    const std::vector<Shape>& shapes() const { return shapes_; }

    /// Indices of the shapes listed in cell `cell` (flat index).
    std::span<const int> cell_shapes(int cell) const {
        return {cell_items_.data() + cell_start_[cell],
                static_cast<std::size_t>(cell_start_[cell + 1] - cell_start_[cell])};
    }

    /// Calls `visit(shape_index)` once for each shape whose bounding box overlaps the box
    /// [lo, hi]; returns early (false) if `visit` returns false.
    template <class Visit>
    bool for_each_shape_near(Vec2 lo, Vec2 hi, Visit&& visit) const {
        const int c0 = Grid::col_of(lo.x), c1 = Grid::col_of(hi.x);
        const int r0 = Grid::row_of(hi.y), r1 = Grid::row_of(lo.y);
        // A shape may be listed in several of these cells: report it in the first one only,
        // i.e. the cell holding the lower-left-most corner of (shape box intersect query box).
        for (int r = r0; r <= r1; ++r) {
            for (int c = c0; c <= c1; ++c) {
                for (int i : cell_shapes(Grid::index(c, r))) {
                    const Shape& s = shapes_[static_cast<std::size_t>(i)];
                    if (s.hi.x < lo.x || s.lo.x > hi.x || s.hi.y < lo.y || s.lo.y > hi.y) continue;
                    const int first_c = Grid::col_of(std::max(s.lo.x, lo.x));
                    const int first_r = Grid::row_of(std::min(s.hi.y, hi.y));
                    if (first_c != c || first_r != r) continue;
                    if (!visit(i)) return false;
                }
            }
        }
        return true;
    }

    /// Nearest hit of the ray `origin + t * direction` (unit direction, 0 <= t <= max_distance)
    /// with any shape, walking the grid cells along the ray (Amanatides-Woo) and stopping as soon
    /// as the best hit lies before the current cell's exit.
    RayHit raycast(Vec2 origin, Vec2 direction, double max_distance) const {
        RayHit best;
        int col = Grid::col_of(origin.x), row = Grid::row_of(origin.y);
        const double inf = std::numeric_limits<double>::infinity();
        // Parametric distance to the next vertical / horizontal cell boundary, and per cell.
        const int step_col = direction.x > 0 ? 1 : -1;
        const int step_row = direction.y > 0 ? -1 : 1;  // rows grow towards -y
        double t_next_x = inf, t_next_y = inf, dt_x = inf, dt_y = inf;
        if (direction.x != 0.0) {
            const int boundary_col = direction.x > 0 ? col + 1 : col;
            const double bx = Grid::origin_x + Grid::cell_size * boundary_col;
            t_next_x = (bx - origin.x) / direction.x;
            dt_x = Grid::cell_size / std::abs(direction.x);
            if (direction.x > 0 ? col == Grid::size - 1 : col == 0) t_next_x = inf;
        }
        if (direction.y != 0.0) {
            const int boundary_row = direction.y > 0 ? row : row + 1;
            const double by = Grid::origin_y - Grid::cell_size * boundary_row;
            t_next_y = (by - origin.y) / direction.y;
            dt_y = Grid::cell_size / std::abs(direction.y);
            if (direction.y > 0 ? row == 0 : row == Grid::size - 1) t_next_y = inf;
        }
        for (;;) {
            for (int i : cell_shapes(Grid::index(col, row)))
                nav::raycast(shapes_[static_cast<std::size_t>(i)], origin, direction, max_distance,
                             best);
            const double t_exit = std::min(t_next_x, t_next_y);
            if (best.distance <= t_exit || t_exit > max_distance) break;
            if (t_next_x < t_next_y) {
                col += step_col;
                t_next_x = (col == 0 || col == Grid::size - 1) ? inf : t_next_x + dt_x;
            } else {
                row += step_row;
                t_next_y = (row == 0 || row == Grid::size - 1) ? inf : t_next_y + dt_y;
            }
        }
        return best;
    }

    /// Nearest hit testing every shape (no broad phase): the reference the tests compare with.
    RayHit raycast_brute_force(Vec2 origin, Vec2 direction, double max_distance) const {
        RayHit best;
        for (const Shape& s : shapes_) nav::raycast(s, origin, direction, max_distance, best);
        return best;
    }

  private:
    // Calls f(cell, shape) for each cell whose (outward-unbounded) area meets the shape's box.
    template <class F>
    void for_each_cell_pair(F&& f) const {
        for (int i = 0; i < static_cast<int>(shapes_.size()); ++i) {
            const Shape& s = shapes_[static_cast<std::size_t>(i)];
            // A hair of slack lists a shape lying on a cell boundary (a corridor wall) in both
            // neighbouring cells.
            constexpr double slack = 1e-9;
            const int c0 = Grid::col_of(s.lo.x - slack), c1 = Grid::col_of(s.hi.x + slack);
            const int r0 = Grid::row_of(s.hi.y + slack), r1 = Grid::row_of(s.lo.y - slack);
            for (int r = r0; r <= r1; ++r)
                for (int c = c0; c <= c1; ++c) f(Grid::index(c, r), i);
        }
    }

    std::vector<Shape> shapes_;
    std::array<int, Grid::cell_total + 1> cell_start_{};
    std::vector<int> cell_items_;
};

}  // namespace maskrl::envs::nav
