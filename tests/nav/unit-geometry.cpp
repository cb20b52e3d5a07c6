// Geometry of the navigation task: ray casts against each shape kind, overlap and distance
// tests, and the grid broad phase against brute force.

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "maskrl/envs/nav/geometry.hpp"
#include "maskrl/envs/nav/map.hpp"
#include "maskrl/random.hpp"

using namespace maskrl::envs::nav;

namespace {

using std::numbers::pi;

struct RayCase {
    std::string name;
    Shape shape;
    Vec2 origin;
    double heading;  // ray direction (rad)
    double max_range;
    bool hit;
    double distance;  // expected when hit
    Vec2 normal;      // expected when hit
};

}  // namespace

TEST_CASE("nav geometry: ray casts against each shape kind") {
    const double c30 = std::cos(pi / 6), s30 = std::sin(pi / 6);
    // A table: kept as written.
    // clang-format off
    const std::vector<RayCase> cases = {
        {"box face on", make_rectangle({1, 0}, 0.2, 0.4, 0.0), {0, 0}, 0.0, 2.0, true, 0.9,
         {-1, 0}},
        {"box turned 90 deg", make_rectangle({1, 0}, 0.2, 0.4, pi / 2), {0, 0}, 0.0, 2.0, true,
         0.8, {-1, 0}},
        {"box turned 30 deg", make_rectangle({1, 0}, 0.2, 0.2, pi / 6), {0, 0}, 0.0, 2.0, true,
         1.0 - 0.1 / c30, {-c30, -s30}},
        {"box from above", make_rectangle({0, 0}, 0.4, 0.2, 0.0), {0.1, 1}, -pi / 2, 2.0, true,
         0.9, {0, 1}},
        {"box from the right", make_rectangle({0, 0}, 0.4, 0.2, 0.0), {1, 0.05}, pi, 2.0, true,
         0.8, {1, 0}},
        {"box beside the ray", make_rectangle({1, 0.3}, 0.2, 0.4, 0.0), {0, 0}, 0.0, 2.0, false,
         0, {}},
        {"box behind", make_rectangle({-1, 0}, 0.2, 0.4, 0.0), {0, 0}, 0.0, 2.0, false, 0, {}},
        {"box out of range", make_rectangle({1, 0}, 0.2, 0.4, 0.0), {0, 0}, 0.0, 0.85, false, 0,
         {}},
        {"circle head on", make_circle({1, 0}, 0.05), {0, 0}, 0.0, 2.0, true, 0.95, {-1, 0}},
        {"circle diagonal", make_circle({1, 1}, 0.1), {0, 0}, pi / 4, 2.0, true,
         std::sqrt(2.0) - 0.1, {-std::sqrt(0.5), -std::sqrt(0.5)}},
        {"circle grazed", make_circle({1, 0.06}, 0.05), {0, 0}, 0.0, 2.0, false, 0, {}},
        {"circle behind", make_circle({-1, 0}, 0.05), {0, 0}, 0.0, 2.0, false, 0, {}},
        {"wall from the left", make_segment({1, -1}, {1, 1}), {0, 0}, 0.0, 2.0, true, 1.0,
         {-1, 0}},
        {"wall from the right", make_segment({1, -1}, {1, 1}), {2, 0}, pi, 2.0, true, 1.0,
         {1, 0}},
        {"wall at 45 deg", make_segment({1, -1}, {1, 1}), {0, 0}, pi / 4, 2.0, true,
         std::sqrt(2.0), {-1, 0}},
        {"wall past its end", make_segment({1, -1}, {1, 1}), {0, 0}, 1.2, 2.0, false, 0, {}},
        {"wall parallel", make_segment({1, -1}, {1, 1}), {0, 0}, pi / 2, 2.0, false, 0, {}},
    };
    // clang-format on
    for (const RayCase& c : cases) {
        CAPTURE(c.name);
        RayHit hit;
        const bool met = raycast(c.shape, c.origin, unit(c.heading), c.max_range, hit);
        CHECK(met == c.hit);
        CHECK(hit.hit() == c.hit);
        if (c.hit) {
            CHECK(hit.distance == doctest::Approx(c.distance).epsilon(1e-12));
            CHECK(hit.normal.x == doctest::Approx(c.normal.x).epsilon(1e-12));
            CHECK(hit.normal.y == doctest::Approx(c.normal.y).epsilon(1e-12));
        }
    }
}

TEST_CASE("nav geometry: a ray keeps the nearest of several hits") {
    RayHit best;
    raycast(make_segment({2, -1}, {2, 1}), {0, 0}, {1, 0}, 5.0, best);
    raycast(make_circle({1, 0}, 0.1), {0, 0}, {1, 0}, 5.0, best);
    raycast(make_rectangle({1.5, 0}, 0.2, 0.2, 0.0), {0, 0}, {1, 0}, 5.0, best);
    CHECK(best.distance == doctest::Approx(0.9));
}

TEST_CASE("nav geometry: overlap and distance between convex shapes") {
    const Shape a = make_rectangle({0, 0}, 0.2, 0.2, 0.0);
    const Shape b = make_rectangle({0.22, 0}, 0.2, 0.2, pi / 4);  // corner reaches x = 0.0786
    const Shape c = make_rectangle({0.35, 0}, 0.2, 0.2, 0.0);
    CHECK(convex_overlap(a.convex(), b.convex()));
    CHECK_FALSE(convex_overlap(a.convex(), c.convex()));
    CHECK(convex_distance(a.convex(), c.convex()) == doctest::Approx(0.15));
    CHECK(convex_overlap(a.convex(), c.convex(), 0.15));

    const Shape jar = make_circle({0.2, 0}, 0.05);
    CHECK(convex_distance(a.convex(), jar.convex()) == doctest::Approx(0.1));  // to the centre
    CHECK_FALSE(convex_overlap(a.convex(), jar.convex()));
    CHECK(convex_overlap(a.convex(), jar.convex(), 0.051));

    // A capsule (segment with radius) against a wall.
    const std::array<Vec2, 2> axis = {Vec2{0, -0.1}, Vec2{0, 0.1}};
    const ConvexView capsule{axis.data(), 2, 0.015};
    const Shape wall = make_segment({0.02, -1}, {0.02, 1});
    CHECK(convex_distance(capsule, wall.convex()) == doctest::Approx(0.02));
    CHECK_FALSE(convex_overlap(capsule, wall.convex()));
    CHECK(convex_overlap(capsule, wall.convex(), 0.0051));
    // Crossing segments intersect; a point inside a box is at distance 0.
    CHECK(convex_distance(make_segment({-1, 0}, {1, 0}).convex(),
                          make_segment({0, -1}, {0, 1}).convex()) == 0.0);
    CHECK(distance_to(a, {0.05, 0.05}) == 0.0);
    CHECK(distance_to(a, {0.4, 0.0}) == doctest::Approx(0.3));
    CHECK(distance_to(jar, {0.5, 0.0}) == doctest::Approx(0.25));
}

TEST_CASE("nav geometry: grid cells and angle wrapping") {
    CHECK(Grid::center(0, 0) == Vec2{-1.5, 1.5});
    CHECK(Grid::center(6, 6) == Vec2{1.5, -1.5});
    CHECK(Grid::col_of(-1.79) == 0);
    CHECK(Grid::col_of(1.79) == 6);
    CHECK(Grid::col_of(0.0) == 3);
    CHECK(Grid::row_of(1.6) == 0);
    CHECK(Grid::row_of(-1.6) == 6);
    CHECK(wrap_angle(3 * pi / 2) == doctest::Approx(-pi / 2));
    CHECK(wrap_angle(-3 * pi / 2) == doctest::Approx(pi / 2));
    CHECK(wrap_angle(0.25) == doctest::Approx(0.25));
}

TEST_CASE("nav geometry: the grid broad phase finds what brute force finds") {
    maskrl::Rng rng(42);
    int hits = 0;
    for (int m = 0; m < 20; ++m) {
        const Difficulty d = m % 2 == 0 ? Difficulty{MapKind::random, 25, 5, 12}
                                        : Difficulty{MapKind::corridor, 10, 5, 6};
        const Map map = make_map(d, rng);
        World world;
        build_world(map, world);
        for (int r = 0; r < 500; ++r) {
            const Vec2 origin{rng.uniform(-1.79, 1.79), rng.uniform(-1.79, 1.79)};
            const Vec2 dir = unit(rng.uniform(-pi, pi));
            const double range = rng.uniform(0.1, 3.0);
            const RayHit fast = world.raycast(origin, dir, range);
            const RayHit slow = world.raycast_brute_force(origin, dir, range);
            REQUIRE(fast.hit() == slow.hit());
            if (fast.hit()) {
                ++hits;
                CHECK(fast.distance == slow.distance);
            }
        }
        // Box queries report each nearby shape exactly once.
        for (int q = 0; q < 100; ++q) {
            const Vec2 p{rng.uniform(-1.8, 1.8), rng.uniform(-1.8, 1.8)};
            const double h = rng.uniform(0.01, 0.6);
            const Vec2 lo{p.x - h, p.y - h}, hi{p.x + h, p.y + h};
            std::vector<int> seen(world.shapes().size(), 0);
            world.for_each_shape_near(lo, hi, [&](int i) {
                ++seen[static_cast<std::size_t>(i)];
                return true;
            });
            for (std::size_t i = 0; i < world.shapes().size(); ++i) {
                const Shape& s = world.shapes()[i];
                const bool boxes_meet =
                    !(s.hi.x < lo.x || s.lo.x > hi.x || s.hi.y < lo.y || s.lo.y > hi.y);
                CHECK(seen[i] == (boxes_meet ? 1 : 0));
            }
        }
    }
    CHECK(hits > 1000);
}
