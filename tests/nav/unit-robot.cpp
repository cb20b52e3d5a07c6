// The navigation robot: actions, exact kinematics, collision response, touch sensors, sonars.

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "maskrl/envs/nav/map.hpp"
#include "maskrl/envs/nav/robot.hpp"
#include "maskrl/random.hpp"

using namespace maskrl::envs::nav;

namespace {

using std::numbers::pi;

World world_of(const std::vector<Shape>& shapes) {
    World w;
    w.assign(shapes);
    return w;
}

// Drives for `steps` control steps at constant wheel speeds; returns the last move's result.
MoveResult drive(Pose& pose, WheelSpeeds w, const World& world, int steps) {
    MoveResult last;
    for (int i = 0; i < steps; ++i) last = move_robot(pose, w, world);
    return last;
}

SonarReadings read_clean(const Pose& pose, const World& world) {
    SonarReadings r{};
    SonarArray().read(pose, world, r, nullptr);
    return r;
}

}  // namespace

TEST_CASE("nav robot: actions change wheel speeds by 0.25 and saturate at +-1") {
    struct Case {
        WheelSpeeds before;
        int action;
        WheelSpeeds after;
    };
    const std::vector<Case> cases = {
        {{0, 0}, forward, {0.25, 0.25}},       {{0, 0}, backward, {-0.25, -0.25}},
        {{0, 0}, turn_left, {-0.25, 0.25}},    {{0, 0}, turn_right, {0.25, -0.25}},
        {{0.5, -0.5}, no_action, {0.5, -0.5}}, {{1, 1}, forward, {1, 1}},
        {{0.75, 1}, forward, {1, 1}},          {{-1, -1}, backward, {-1, -1}},
        {{-1, 1}, turn_left, {-1, 1}},         {{1, -1}, turn_right, {1, -1}},
        {{-1, 0.5}, turn_left, {-1, 0.75}},    {{1, 1}, turn_right, {1, 0.75}},
    };
    for (const Case& c : cases) {
        CAPTURE(c.action);
        CHECK(apply_action(c.before, c.action) == c.after);
    }
    WheelSpeeds w;
    for (int i = 0; i < 10; ++i) w = apply_action(w, forward);
    CHECK(w == WheelSpeeds{1, 1});
    for (int i = 0; i < 20; ++i) w = apply_action(w, turn_right);
    CHECK(w == WheelSpeeds{1, -1});
}

TEST_CASE("nav robot: exact kinematics") {
    SUBCASE("full speed straight for 100 steps covers 0.128 m") {
        Pose p{{0, 0}, 0.0};
        for (int i = 0; i < 100; ++i) p = integrate(p, {1, 1}, step_seconds);
        CHECK(p.position.x == doctest::Approx(0.128).epsilon(1e-12));
        CHECK(p.position.y == doctest::Approx(0.0).epsilon(1e-12));
        CHECK(p.yaw == 0.0);
        Pose q{{0.5, -0.2}, pi / 2};
        for (int i = 0; i < 100; ++i) q = integrate(q, {-1, -1}, step_seconds);
        CHECK(q.position.y == doctest::Approx(-0.328).epsilon(1e-12));
    }
    SUBCASE("turning in place: 2 r / L rad/s, the origin stays put") {
        Pose p{{0.3, 0.4}, 0.1};
        for (int i = 0; i < 100; ++i) p = integrate(p, {-1, 1}, step_seconds);
        CHECK(p.yaw == doctest::Approx(0.1 + 2.0 * 0.04 / 0.12 * 3.2).epsilon(1e-12));
        CHECK(p.position.x == doctest::Approx(0.3).epsilon(1e-12));
        CHECK(p.position.y == doctest::Approx(0.4).epsilon(1e-12));
        Pose q{{0, 0}, 0.0};
        for (int i = 0; i < 50; ++i) q = integrate(q, {0.5, -0.5}, step_seconds);
        CHECK(q.yaw == doctest::Approx(-0.5 * 2.0 * 0.04 / 0.12 * 1.6).epsilon(1e-12));
    }
    SUBCASE("arcs: one long step equals many short ones and a fine Euler integration") {
        const WheelSpeeds w{0.25, 1.0};
        const Pose start{{-0.2, 0.1}, 0.7};
        const Pose once = integrate(start, w, 3.2);
        Pose stepped = start;
        for (int i = 0; i < 100; ++i) stepped = integrate(stepped, w, step_seconds);
        CHECK(stepped.position.x == doctest::Approx(once.position.x).epsilon(1e-12));
        CHECK(stepped.position.y == doctest::Approx(once.position.y).epsilon(1e-12));
        CHECK(stepped.yaw == doctest::Approx(once.yaw).epsilon(1e-12));
        Pose euler = start;
        const int n = 200000;
        const double dt = 3.2 / n;
        for (int i = 0; i < n; ++i) {
            euler.position = euler.position + linear_speed(w) * dt * unit(euler.yaw);
            euler.yaw += turn_rate(w) * dt;
        }
        CHECK(euler.position.x == doctest::Approx(once.position.x).epsilon(1e-5));
        CHECK(euler.position.y == doctest::Approx(once.position.y).epsilon(1e-5));
        CHECK(euler.yaw == doctest::Approx(once.yaw).epsilon(1e-9));
        // The radius of the arc is v / w.
        const double radius = linear_speed(w) / turn_rate(w);
        const Vec2 centre = start.position + radius * perp(unit(start.yaw));
        CHECK(length(once.position - centre) == doctest::Approx(radius).epsilon(1e-12));
    }
}

TEST_CASE("nav robot: driving into a wall stops in contact, reversing clears it") {
    const World world = world_of({make_segment({0.3, -1}, {0.3, 1})});
    const double front = bumper_x + bumper_radius;  // bumper tip, 0.0625 ahead

    SUBCASE("head on: both bumpers") {
        Pose p{{0, 0}, 0.0};
        const MoveResult m = drive(p, {1, 1}, world, 300);
        CHECK(m.blocked);
        CHECK(m.fraction < 1e-3);
        CHECK(p.position.x <= 0.3 - front);
        CHECK(p.position.x > 0.3 - front - 1e-6);
        CHECK_FALSE(robot_overlaps(p, world));
        const TouchReadings t = read_touch(p, world);
        CHECK(t.left);
        CHECK(t.right);
        // The sonar looking ahead sits 11.5 mm behind the bumper tip: it reads 0.
        CHECK(read_clean(p, world)[6] == 0.0f);

        const MoveResult back = drive(p, {-1, -1}, world, 10);
        CHECK_FALSE(back.blocked);
        CHECK(p.position.x == doctest::Approx(0.3 - front - 0.0128).epsilon(1e-6));
        const TouchReadings clear = read_touch(p, world);
        CHECK_FALSE(clear.left);
        CHECK_FALSE(clear.right);
    }
    SUBCASE("turned left: the right bumper meets the wall first") {
        Pose p{{0, 0}, 0.3};
        drive(p, {1, 1}, world, 400);
        const TouchReadings t = read_touch(p, world);
        CHECK(t.right);
        CHECK_FALSE(t.left);
        CHECK_FALSE(robot_overlaps(p, world));
        CHECK(p.yaw == 0.3);  // not turned by the wall
        // 17 degrees off the normal is inside the friction cone (mu = 1: 45 degrees): it sticks.
        const Pose stuck = p;
        drive(p, {1, 1}, world, 50);
        CHECK(p.position.y == doctest::Approx(stuck.position.y).epsilon(1e-9));
    }
    SUBCASE("a glancing push slides along the wall, friction taking its share") {
        Pose p{{0, 0}, 1.2};           // 69 degrees off the wall's normal
        drive(p, {1, 1}, world, 800);  // reaches the wall after about 560 steps
        const double y0 = p.position.y;
        drive(p, {1, 1}, world, 100);
        CHECK_FALSE(robot_overlaps(p, world));
        CHECK(p.position.x < 0.3 - footprint_half.x);
        // per step: tangential 1.28 mm * sin 1.2 minus mu * normal 1.28 mm * cos 1.2
        const double expected = 100 * 0.00128 * (std::sin(1.2) - contact_friction * std::cos(1.2));
        CHECK(p.position.y - y0 == doctest::Approx(expected).epsilon(0.02));
    }
    SUBCASE("turned right: the left bumper meets the wall first") {
        Pose p{{0, 0}, -0.3};
        drive(p, {1, 1}, world, 400);
        const TouchReadings t = read_touch(p, world);
        CHECK(t.left);
        CHECK_FALSE(t.right);
    }
    SUBCASE("backing into the wall: blocked, no touch") {
        Pose p{{0, 0}, pi};
        const MoveResult m = drive(p, {-1, -1}, world, 400);
        CHECK(m.blocked);
        CHECK(p.position.x <= 0.3 - footprint_half.x);
        CHECK(p.position.x > 0.3 - footprint_half.x - 1e-6);
        const TouchReadings t = read_touch(p, world);
        CHECK_FALSE(t.left);
        CHECK_FALSE(t.right);
    }
    SUBCASE("turning in place against the wall stays clear of it") {
        Pose p{{0, 0}, 0.0};
        drive(p, {1, 1}, world, 300);
        for (int i = 0; i < 200; ++i) {
            move_robot(p, {-1, 1}, world);
            REQUIRE_FALSE(robot_overlaps(p, world));
        }
        CHECK(read_touch(p, world).right);  // the right bumper end swung into the wall
    }
}

TEST_CASE("nav robot: corners of boxes and chair legs block without overlap") {
    for (const ContactModel contact : {ContactModel::axes, ContactModel::rigid}) {
        CAPTURE(contact_model_name(contact));
        const World world = world_of({make_rectangle({0.2, 0.2}, 0.1, 0.1, pi / 4),
                                      make_rectangle({-0.25, 0.0}, 0.03, 0.031, 0.2),
                                      make_circle({0.0, -0.22}, 0.05)});
        maskrl::Rng rng(5);
        for (int trial = 0; trial < 20; ++trial) {
            Pose p{{0, 0}, rng.uniform(-pi, pi)};
            WheelSpeeds w;
            for (int i = 0; i < 400; ++i) {
                if (i % 25 == 0) w = apply_action(w, static_cast<int>(rng.below(5)));
                move_robot(p, w, world, step_seconds, contact);
                REQUIRE_FALSE(robot_overlaps(p, world));
            }
        }
    }
}

TEST_CASE("nav robot: no pose ever overlaps on long random drives in crowded maps") {
    for (const ContactModel contact : {ContactModel::axes, ContactModel::rigid}) {
        CAPTURE(contact_model_name(contact));
        maskrl::Rng rng(2024);
        int blocked = 0, touching = 0;
        for (int m = 0; m < 12; ++m) {
            const Difficulty d = m % 3 == 2 ? Difficulty{MapKind::corridor, 10, 6, 6}
                                            : Difficulty{MapKind::random, 25, 10, 12};
            const Map map = make_map(d, rng);
            World world;
            build_world(map, world);
            Pose p = map.robot_pose();
            WheelSpeeds w;
            REQUIRE_FALSE(robot_overlaps(p, world));
            for (int i = 0; i < 5000; ++i) {
                // Mostly forward so that the robot keeps meeting things.
                const double u = rng.uniform();
                const int action = u < 0.4    ? forward
                                   : u < 0.55 ? backward
                                   : u < 0.7  ? turn_left
                                   : u < 0.85 ? turn_right
                                              : no_action;
                w = apply_action(w, action);
                const Pose before = p;
                blocked += move_robot(p, w, world, step_seconds, contact).blocked ? 1 : 0;
                // Never further than commanded: the heading no further than the free arc turns it,
                // the origin no further than the arc moves it plus (rigid contact) the push of a
                // blocked turn, at most the swing of the robot's farthest point.
                const Pose free_end = integrate(before, w, step_seconds);
                const double turn = std::abs(free_end.yaw - before.yaw);
                // (rigid: plus the turn of the contacts' own torque, a step's push of at most 1.3
                // mm at
                // a lever of at most robot_reach over rigid_turn_resistance^2, ~1e-6 rad a contact)
                REQUIRE(std::abs(p.yaw - before.yaw) <= turn + 1e-5);
                const double push = contact == ContactModel::rigid ? robot_reach * turn : 0.0;
                REQUIRE(length(p.position - before.position) <=
                        length(free_end.position - before.position) + push + 1e-6);
                REQUIRE_FALSE(robot_overlaps(p, world));
                REQUIRE(std::abs(p.position.x) < arena_half);
                REQUIRE(std::abs(p.position.y) < arena_half);
                const TouchReadings t = read_touch(p, world);
                touching += t.left || t.right;
            }
        }
        CHECK(blocked > 100);  // the drive did meet obstacles
        CHECK(touching > 50);
    }
}

TEST_CASE("nav robot: sonar lookup table and noise fraction") {
    struct Case {
        double distance, value, fraction;
    };
    const std::vector<Case> cases = {
        {0.0, 0.0, 0.0},     {0.015, 0.0, 0.0},     {0.1325, 12.5, 0.0125},
        {0.25, 25.0, 0.025}, {0.375, 37.5, 0.025},  {0.5, 50.0, 0.025},
        {0.75, 75.0, 0.025}, {0.875, 87.5, 0.0125}, {1.0, 100.0, 0.0},
    };
    for (const Case& c : cases) {
        CAPTURE(c.distance);
        CHECK(sonar_value(c.distance) == doctest::Approx(c.value));
        CHECK(sonar_noise_fraction(c.distance) == doctest::Approx(c.fraction));
    }
    CHECK(sonar_yaw(0) == doctest::Approx(pi / 2));
    CHECK(sonar_yaw(6) == doctest::Approx(0.0));
    CHECK(sonar_yaw(12) == doctest::Approx(-pi / 2));
}

TEST_CASE("nav robot: sonars see a wall only close to perpendicular") {
    // A wall 0.5 m ahead of the sonars' mounting point.
    const double wall_x = sonar_origin.x + 0.5;
    const World world = world_of({make_segment({wall_x, -3}, {wall_x, 3})});
    const SonarReadings r = read_clean({{0, 0}, 0.0}, world);
    // Each sonar reads its ray nearest to the normal: 1/3 of the half aperture off its axis
    // for the one straight ahead, 15 deg - 0.05 rad for its neighbours; beyond 22.5 deg no echo.
    const double inner = sonar_aperture / 6.0;
    CHECK(r[6] == doctest::Approx(100.0 * 0.5 / std::cos(inner)).epsilon(1e-6));
    const double side = pi / 12 - 0.5 * sonar_aperture;
    CHECK(r[5] == doctest::Approx(100.0 * 0.5 / std::cos(side)).epsilon(1e-6));
    CHECK(r[7] == doctest::Approx(100.0 * 0.5 / std::cos(side)).epsilon(1e-6));
    for (int i : {0, 1, 2, 3, 4, 8, 9, 10, 11, 12}) {
        CAPTURE(i);
        CHECK(r[static_cast<std::size_t>(i)] == 100.0f);
    }

    struct Case {
        double incidence_deg;
        bool echo;
    };
    for (const Case& c : std::vector<Case>{{0, true},
                                           {10, true},
                                           {19, true},
                                           {26, false},
                                           {40, false},
                                           {-10, true},
                                           {-40, false}}) {
        CAPTURE(c.incidence_deg);
        const SonarReadings t = read_clean({{0, 0}, c.incidence_deg * pi / 180.0}, world);
        CHECK((t[6] < 100.0f) == c.echo);
        if (c.echo) CHECK(t[6] > 49.0f);
    }
}

TEST_CASE("nav robot: sonar range, nearest echoing ray, and noise") {
    const Pose pose{{0, 0}, 0.0};
    SUBCASE("nothing within 1 m reads 100") {
        const double x = sonar_origin.x + 1.05;
        CHECK(read_clean(pose, world_of({make_segment({x, -3}, {x, 3})}))[6] == 100.0f);
        const double y = sonar_origin.x + 0.99;
        CHECK(read_clean(pose, world_of({make_segment({y, -3}, {y, 3})}))[6] > 98.0f);
    }
    SUBCASE("a small box on one ray of the sonar gives the reading") {
        const double wall_x = sonar_origin.x + 0.8;
        const double ray = 0.5 * sonar_aperture;  // the sonar's leftmost ray
        const Vec2 box_centre = sonar_origin + 0.3075 * unit(ray);
        const World world = world_of({make_segment({wall_x, -3}, {wall_x, 3}),
                                      make_rectangle(box_centre, 0.015, 0.015, ray)});
        std::array<SonarEcho, sonar_count> echoes{};
        SonarReadings r{};
        SonarArray().read(pose, world, r, nullptr, &echoes);
        CHECK(echoes[6].echo);
        CHECK(echoes[6].distance == doctest::Approx(0.3).epsilon(1e-9));
        CHECK(r[6] == doctest::Approx(30.0).epsilon(1e-6));
        const World open = world_of({make_segment({wall_x, -3}, {wall_x, 3})});
        CHECK(read_clean(pose, open)[6] > 80.0f);
    }
    SUBCASE("Gaussian noise with standard deviation 2.5 % of the value at 0.5 m") {
        const double wall_x = sonar_origin.x + 0.5;
        const World world = world_of({make_segment({wall_x, -3}, {wall_x, 3})});
        const double clean = read_clean(pose, world)[6];
        maskrl::Rng rng(11);
        SonarArray sonars;
        double sum = 0.0, sum2 = 0.0;
        const int n = 4000;
        for (int i = 0; i < n; ++i) {
            SonarReadings r{};
            sonars.read(pose, world, r, &rng);
            sum += r[6];
            sum2 += r[6] * r[6];
            CHECK(r[0] == 100.0f);  // no echo: no noise
        }
        const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
        CHECK(mean == doctest::Approx(clean).epsilon(0.002));
        CHECK(sd == doctest::Approx(0.025 * clean).epsilon(0.08));
    }
}

TEST_CASE("nav robot: the sonars' broad phase reads what casting every ray at every shape reads") {
    maskrl::Rng rng(31);
    const SonarArray sonars;
    const double min_cos = std::cos(sonar_max_incidence);
    int echoes = 0;
    for (int m = 0; m < 10; ++m) {
        const Difficulty d = m % 2 == 0 ? Difficulty{MapKind::random, 25, 5, 12}
                                        : Difficulty{MapKind::corridor, 10, 5, 6};
        const Map map = make_map(d, rng);
        World world;
        build_world(map, world);
        for (int k = 0; k < 300; ++k) {
            const Pose pose{{rng.uniform(-1.7, 1.7), rng.uniform(-1.7, 1.7)}, rng.uniform(-pi, pi)};
            if (robot_overlaps(pose, world)) continue;
            SonarReadings fast{};
            sonars.read(pose, world, fast, nullptr);
            const Vec2 origin = pose.position + rotate(sonar_origin, pose.yaw);
            for (int i = 0; i < sonar_count; ++i) {
                double nearest = std::numeric_limits<double>::infinity();
                for (int j = 0; j < sonar_rays; ++j) {
                    const Vec2 dir = rotate(sonars.ray_direction(i, j), pose.yaw);
                    const RayHit h = world.raycast_brute_force(origin, dir, sonar_range);
                    if (h.hit() && -dot(dir, h.normal) >= min_cos)
                        nearest = std::min(nearest, h.distance);
                }
                const double expected = nearest <= sonar_range ? sonar_value(nearest) : 100.0;
                echoes += nearest <= sonar_range;
                CHECK(fast[static_cast<std::size_t>(i)] == static_cast<float>(expected));
            }
        }
    }
    CHECK(echoes > 2000);
}

TEST_CASE("nav contact: resolve_contacts removes the approach, keeps the slide, obeys friction") {
    ContactSet one;
    one.add({{-1.0, 0.0}, {0.0, 0.0}, 0.0});  // a wall ahead (+x), touched at the origin
    // Head-on: nothing is left.
    const Displacement head_on = resolve_contacts({0.001, 0.0, 0.0}, one, 0.0, 1.0);
    CHECK(std::abs(head_on.x) < 1e-15);
    CHECK(std::abs(head_on.y) < 1e-15);
    // At 30 degrees off the normal, frictionless: the tangential part stays whole.
    const Displacement slide =
        resolve_contacts({0.001 * std::cos(pi / 6), 0.0005, 0.0}, one, 0.0, 1.0);
    CHECK(std::abs(slide.x) < 1e-12);
    CHECK(slide.y == doctest::Approx(0.0005).epsilon(1e-9));
    // With friction 1 the same push sticks (tangent 0.5 < mu x normal 0.87); with friction 0.25
    // it slides by what the cone leaves: 0.5 - 0.25 x 0.866 of 1 mm.
    const Displacement stuck =
        resolve_contacts({0.001 * std::cos(pi / 6), 0.0005, 0.0}, one, 1.0, 1.0);
    CHECK(std::abs(stuck.y) < 1e-12);
    const Displacement rubbed =
        resolve_contacts({0.001 * std::cos(pi / 6), 0.0005, 0.0}, one, 0.25, 1.0);
    CHECK(rubbed.y == doctest::Approx(0.0005 - 0.25 * 0.001 * std::cos(pi / 6)).epsilon(1e-6));
    // Moving away is never held back.
    const Displacement away = resolve_contacts({-0.001, 0.0003, 0.0}, one, 1.0, 1.0);
    CHECK(away.x == doctest::Approx(-0.001));
    CHECK(away.y == doctest::Approx(0.0003));
}

TEST_CASE("nav contact: a turn that a corner blocks pushes the body away instead") {
    // The rear-left corner (-0.05, 0.07) touches a face on its -x side; turning left
    // (counter-clockwise) would swing the corner into it, along -x.
    ContactSet corner;
    corner.add({{1.0, 0.0}, {-0.05, 0.07}, 0.0});
    const double turn = 0.02;
    const Displacement d = resolve_contacts({0.0, 0.0, turn}, corner, 0.0, 1.0);
    // The corner's velocity along the normal: x + yaw * cross(arm, n)... opens by its bias.
    const double lever = cross(Vec2{-0.05, 0.07}, Vec2{1.0, 0.0});
    const double opening = d.x + lever * d.yaw;
    CHECK(opening == doctest::Approx(0.75 * length(Vec2{-0.05, 0.07}) * turn * turn));
    CHECK(d.yaw > 0.99 * turn);  // the heading is held by the wheels: the turn goes on
    CHECK(d.x > 0.0);            // and the body moves away from the face
    CHECK(std::abs(d.y) < 1e-12);
}

TEST_CASE("nav robot: the rigid contact does not depend on how the scene lies in the arena") {
    // The same glancing push (20 degrees) at a box face, with the whole scene turned by 0 and 37
    // degrees about the origin: the rigid model's trajectories are the same up to that turn (the
    // axes model's are not: it slides along the arena's axes).
    const auto run = [](double scene_yaw, ContactModel contact) {
        const double c = std::cos(scene_yaw), s = std::sin(scene_yaw);
        const World world =
            world_of({make_rectangle(rotate(Vec2{0.4, 0.0}, c, s), 0.2, 0.6, scene_yaw)});
        Pose p{rotate(Vec2{0.2, -0.28}, c, s), scene_yaw + 70.0 * pi / 180.0};  // 20 deg to it
        std::vector<Pose> path;
        for (int i = 0; i < 300; ++i) {
            move_robot(p, {1.0, 1.0}, world, step_seconds, contact);
            // back into the scene's own frame
            path.push_back({rotate(p.position, c, -s), p.yaw - scene_yaw});
        }
        return path;
    };
    const std::vector<Pose> rigid0 = run(0.0, ContactModel::rigid);
    const std::vector<Pose> rigid37 = run(37.0 * pi / 180.0, ContactModel::rigid);
    const std::vector<Pose> axes0 = run(0.0, ContactModel::axes);
    const std::vector<Pose> axes37 = run(37.0 * pi / 180.0, ContactModel::axes);
    double rigid_gap = 0.0, axes_gap = 0.0;
    for (std::size_t i = 0; i < rigid0.size(); ++i) {
        rigid_gap = std::max(rigid_gap, length(rigid0[i].position - rigid37[i].position));
        axes_gap = std::max(axes_gap, length(axes0[i].position - axes37[i].position));
        CHECK(std::abs(rigid0[i].yaw - rigid37[i].yaw) < 1e-6);
    }
    CHECK(rigid_gap < 1e-5);  // bisection resolves contact poses to 0.5 um of travel
    CHECK(axes_gap > 0.01);   // the first model slides differently along the turned face
    // It did slide along the face (x of the face at 0.3, contact 0.0625 ahead of the origin).
    // It slid along the face, at the whole tangential part of the motion (friction 0): where
    // the free drive would have ended in y (-0.28 + 300 x 1.28 mm x sin 70 degrees).
    CHECK(std::abs(rigid0.back().position.y - (-0.28 + 0.384 * std::sin(70.0 * pi / 180.0))) <
          1e-4);
    const World world0 = world_of({make_rectangle({0.4, 0.0}, 0.2, 0.6, 0.0)});
    CHECK((read_touch(rigid0.back(), world0).left || read_touch(rigid0.back(), world0).right));
}
