// The search use case's parts: the occupancy map on constructed sonar readings, frontier
// targets on constructed maps, the camera's field-of-view and line-of-sight rules and its
// estimate, and a search run with a scripted policy.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include <maskrl/envs/nav/nav_env.hpp>

#include "draw/search_svg.hpp"
#include "search/search.hpp"

using namespace maskrl::envs::nav;
using namespace nav_example;

namespace {

SonarReadings no_echoes() {
    SonarReadings r;
    r.fill(sonar_max_reading);
    return r;
}

// The cell `d` metres along sonar i's axis from the mounting point of a robot at the origin
// heading +x.
GridCell along_sonar(const OccupancyGrid& g, int i, double d) {
    return g.cell_of(sonar_origin + d * unit(sonar_yaw(i)));
}

// A grid with every cell set to `state` (by log-odds well past the thresholds).
OccupancyGrid filled(CellState state) {
    OccupancyGrid g;
    const double l = state == CellState::free ? -2.0 : state == CellState::obstacle ? 2.0 : 0.0;
    for (int i = 0; i < g.cell_count(); ++i) g.add(g.cell(i), l);
    return g;
}

// Sets the cells whose centres lie in the box [lo, hi] to `state`.
void paint(OccupancyGrid& g, Vec2 lo, Vec2 hi, CellState state) {
    const double l = state == CellState::free ? -2.0 : state == CellState::obstacle ? 2.0 : 0.0;
    for (int i = 0; i < g.cell_count(); ++i) {
        const Vec2 p = g.center(g.cell(i));
        if (p.x < lo.x || p.x > hi.x || p.y < lo.y || p.y > hi.y) continue;
        g.add(g.cell(i), -g.log_odds(g.cell(i)) + l);
    }
}

// A known free 2 x 2 m room in the middle of an unknown arena.
OccupancyGrid free_room() {
    OccupancyGrid g;
    paint(g, {-1.0, -1.0}, {1.0, 1.0}, CellState::free);
    return g;
}

}  // namespace

TEST_CASE("occupancy: the sonar table read backwards") {
    for (double d : {0.015, 0.1, 0.25, 0.4, 0.5, 0.8, 1.0})
        CHECK(sonar_distance(sonar_value(d)) == doctest::Approx(d).epsilon(1e-12));
    CHECK(sonar_distance(-5.0) == doctest::Approx(0.015));
    CHECK(sonar_distance(120.0) == doctest::Approx(1.0));
}

TEST_CASE("occupancy: an echo frees the cells before it and marks the cell it comes from") {
    OccupancyGrid g;
    CHECK(g.size() == 72);  // 3.6 m / 0.05 m
    const Pose pose{{0.0, 0.0}, 0.0};
    g.mark_footprint(pose);
    g.update_sonar(pose, 6, 50.0f);  // straight ahead: an echo at 0.5 m
    const OccupancyConfig& c = g.config();
    CHECK(g.state(along_sonar(g, 6, 0.5)) == CellState::obstacle);
    CHECK(g.log_odds(along_sonar(g, 6, 0.5)) == doctest::Approx(c.hit));
    for (double d : {0.1, 0.2, 0.3, 0.4}) {
        CAPTURE(d);
        CHECK(g.state(along_sonar(g, 6, d)) == CellState::free);
        CHECK(g.log_odds(along_sonar(g, 6, d)) == doctest::Approx(c.pass));
    }
    // Nothing is known beyond the echo.
    CHECK(g.state(along_sonar(g, 6, 0.6)) == CellState::unknown);
    CHECK(g.log_odds(along_sonar(g, 6, 0.8)) == 0.0);
    // The robot's own footprint is free.
    CHECK(g.state(g.cell_of({0.0, 0.0})) == CellState::free);
    CHECK(g.log_odds(g.cell_of({0.0, 0.0})) == doctest::Approx(c.log_odds_min));
}

TEST_CASE("occupancy: a missing echo clears a short stretch only, and never erases an obstacle") {
    OccupancyGrid g;
    const Pose pose{{0.0, 0.0}, 0.0};
    const OccupancyConfig& c = g.config();
    // Sonar 0 points left (+y). Something seen there before, 0.25 m out.
    const GridCell seen = along_sonar(g, 0, 0.25);
    g.add(seen, 1.5);
    g.update_sonar(pose, 0, sonar_max_reading);
    // One miss is weaker than one pass: not yet free; a second makes it free.
    CHECK(g.log_odds(along_sonar(g, 0, 0.15)) == doctest::Approx(c.miss));
    CHECK(g.state(along_sonar(g, 0, 0.15)) == CellState::unknown);
    g.update_sonar(pose, 0, sonar_max_reading);
    CHECK(g.state(along_sonar(g, 0, 0.15)) == CellState::free);
    for (int k = 0; k < 50; ++k) g.update(pose, no_echoes());
    // Beyond miss_range (0.4 m) nothing changes, however often the sonar reads 100.
    CHECK(g.state(along_sonar(g, 0, 0.6)) == CellState::unknown);
    CHECK(g.log_odds(along_sonar(g, 0, 0.9)) == 0.0);
    // The obstacle cell keeps its evidence: a sonar misses oblique surfaces.
    CHECK(g.log_odds(seen) == doctest::Approx(1.5));
    CHECK(g.state(seen) == CellState::obstacle);
    // The log-odds are clamped, so a cell can always change its mind again.
    CHECK(g.log_odds(along_sonar(g, 0, 0.15)) == doctest::Approx(c.log_odds_min));
}

TEST_CASE("occupancy: noisy echoes of one wall still give a clean map") {
    // A wall 0.6 m ahead read through the sonar's noise for 200 steps.
    OccupancyGrid g;
    maskrl::Rng rng(5);
    const Pose pose{{0.0, 0.0}, 0.0};
    const double d = 0.6 - sonar_origin.x;
    for (int k = 0; k < 200; ++k) {
        SonarReadings r = no_echoes();
        const double v = sonar_value(d);
        r[6] = static_cast<float>(v + rng.normal() * sonar_noise_fraction(d) * v);
        g.update(pose, r);
    }
    // The noise (1.4 cm here) is below a cell: the echo's cell is an obstacle, the way to it
    // free, and the map does not smear the wall by more than a cell either way.
    CHECK(g.state(g.cell_of({0.6, 0.0})) == CellState::obstacle);
    for (double x = 0.1; x < 0.5; x += 0.05) CHECK(g.state(g.cell_of({x, 0.0})) == CellState::free);
    CHECK(g.state(g.cell_of({0.7, 0.0})) == CellState::unknown);
}

TEST_CASE("occupancy: explored fraction counts the truly free cells the map knows") {
    Map map;  // no obstacles
    World world;
    build_world(map, world);
    CHECK(explored_fraction(OccupancyGrid{}, world) == 0.0);
    CHECK(explored_fraction(filled(CellState::free), world) == 1.0);
    OccupancyGrid half;
    paint(half, {-2.0, -2.0}, {0.0, 2.0}, CellState::free);
    CHECK(explored_fraction(half, world) == doctest::Approx(0.5));
}

TEST_CASE("exploration: the target is a reachable free cell next to unknown space") {
    // Known: a free room x in [-1, 0] around the robot; beyond x = 0 unknown. A second free
    // room at x in [1, 1.5] lies behind an obstacle wall at x = 0.5 to 0.6 that closes it off.
    OccupancyGrid g;
    paint(g, {-1.0, -1.0}, {0.0, 1.0}, CellState::free);
    paint(g, {1.0, -1.7}, {1.5, 1.7}, CellState::free);
    paint(g, {0.85, -1.8}, {0.95, 1.8}, CellState::obstacle);
    const Vec2 robot{-0.5, 0.0};
    const ExplorationConfig config;
    const auto target = choose_frontier_target(g, robot, config);
    REQUIRE(target);
    const GridCell cell = g.cell_of(*target);
    CHECK(g.state(cell) == CellState::free);
    CHECK(next_to_unknown(g, cell));
    const Reachability reach = reachability(g, robot, config.inflation);
    CHECK(reach.steps[static_cast<std::size_t>(g.index(cell))] > 0);
    CHECK(target->x < 0.05);  // in the robot's room, not the closed-off one
    CHECK(length(*target - robot) >= config.min_target_distance);
    CHECK(clear_of_obstacles(g, *target, config.target_clearance));
    // The other room is not reachable: its cells have no BFS distance.
    CHECK(reach.steps[static_cast<std::size_t>(g.index(g.cell_of({1.25, 0.0})))] == -1);
}

TEST_CASE("exploration: no target once all reachable space is explored") {
    // The robot's room is closed by obstacle walls; unknown space only lies outside.
    OccupancyGrid g;
    paint(g, {-1.0, -1.0}, {0.0, 1.0}, CellState::obstacle);
    paint(g, {-0.9, -0.9}, {-0.1, 0.9}, CellState::free);
    const Vec2 robot{-0.5, 0.0};
    CHECK_FALSE(choose_frontier_target(g, robot, ExplorationConfig{}));
    // Fully known arena: nothing to explore either.
    CHECK_FALSE(choose_frontier_target(filled(CellState::free), robot, ExplorationConfig{}));
    // Open one wall: the frontier appears.
    paint(g, {-0.1, -0.4}, {0.0, 0.4}, CellState::free);
    CHECK(choose_frontier_target(g, robot, ExplorationConfig{}));
}

TEST_CASE("exploration: small specks and abandoned places are skipped, the nearest wins") {
    OccupancyGrid g = filled(CellState::free);
    const Vec2 robot{0.0, 0.0};
    // A 2-cell unknown speck 0.5 m away (its frontier: 6 cells) and a large unknown block
    // 1.2 m away (its frontier: a column of 72 cells).
    paint(g, {0.48, -0.03}, {0.57, 0.03}, CellState::unknown);
    paint(g, {-1.8, -1.8}, {-1.2, 1.8}, CellState::unknown);
    ExplorationConfig config;
    auto t = choose_frontier_target(g, robot, config);
    REQUIRE(t);
    CHECK(length(*t - Vec2{0.5, 0.0}) < 0.15);  // the nearer cluster
    config.min_cluster_cells = 20;              // only the big block's frontier is big enough
    t = choose_frontier_target(g, robot, config);
    REQUIRE(t);
    CHECK(t->x < -1.1);
    config.min_cluster_cells = 4;
    const std::array<Vec2, 1> abandoned = {Vec2{0.5, 0.0}};
    t = choose_frontier_target(g, robot, config, abandoned);
    REQUIRE(t);
    CHECK(t->x < -1.1);
}

TEST_CASE("exploration: targets are renewed when reached, explored or stale") {
    OccupancyGrid g = free_room();
    const ExplorationConfig config;
    FrontierExplorer explorer(config, 3);
    const Vec2 start{0.0, 0.0};
    auto first = explorer.update(g, start, 0);
    REQUIRE(first);
    CHECK(first->reason == TargetReason::first);
    CHECK(first->frontier);
    CHECK_FALSE(explorer.update(g, start, 1));  // nothing changed
    // Reached: within 0.1 m.
    const Vec2 near = first->position + Vec2{0.05, 0.0};
    auto second = explorer.update(g, near, 2);
    REQUIRE(second);
    CHECK(second->reason == TargetReason::reached);
    // Stale: no progress for stale_steps.
    CHECK_FALSE(explorer.update(g, near, 2 + config.stale_steps - 1));
    auto third = explorer.update(g, near, 2 + config.stale_steps);
    REQUIRE(third);
    CHECK(third->reason == TargetReason::stale);
    CHECK(explorer.abandoned().size() == 1);
    // Explored: the unknown around the target is filled in; noticed at the next check.
    const long long at = 2 + config.stale_steps;
    paint(g, third->position - Vec2{0.3, 0.3}, third->position + Vec2{0.3, 0.3}, CellState::free);
    auto fourth = explorer.update(g, near, at + config.check_steps);
    REQUIRE(fourth);
    CHECK(fourth->reason == TargetReason::explored);
    // Once nothing is left the explorer says so and only looks around.
    OccupancyGrid known = filled(CellState::free);
    FrontierExplorer done(config, 3);
    auto look = done.update(known, start, 0);
    REQUIRE(look);
    CHECK_FALSE(look->frontier);
    CHECK(done.exhausted());
}

TEST_CASE("exploration: a target the map cuts off is renewed as unreachable") {
    OccupancyGrid g = free_room();
    FrontierExplorer explorer({}, 4);
    const Vec2 robot{0.0, 0.0};
    const auto first = explorer.update(g, robot, 0);
    REQUIRE(first);
    REQUIRE(first->frontier);
    const long long check_steps = ExplorationConfig{}.check_steps;
    // A ring of obstacle cells 0.2 to 0.3 m around the target: the unknown next to it stays,
    // but no path leads there any more.
    for (int i = 0; i < g.cell_count(); ++i) {
        const double d = length(g.center(g.cell(i)) - first->position);
        if (d >= 0.2 && d <= 0.3) g.add(g.cell(i), 4.0);
    }
    CHECK_FALSE(explorer.update(g, robot, check_steps - 1));  // not checked yet
    const auto second = explorer.update(g, robot, check_steps);
    REQUIRE(second);
    CHECK(second->reason == TargetReason::unreachable);
    CHECK(length(second->position - first->position) > 0.3);
}

TEST_CASE("exploration: the random baseline ignores the map") {
    RandomExplorer a(ExplorationConfig{}, 9), b(ExplorationConfig{}, 9);
    const auto ta = a.update(OccupancyGrid{}, {0.0, 0.0}, 0);
    const auto tb = b.update(filled(CellState::obstacle), {0.0, 0.0}, 0);
    REQUIRE(ta);
    REQUIRE(tb);
    CHECK(ta->position == tb->position);
    CHECK(std::abs(ta->position.x) <= arena_half - 0.1);
    CHECK(std::abs(ta->position.y) <= arena_half - 0.1);
}

TEST_CASE("camera: field of view, range and line of sight") {
    World world;  // an empty arena
    build_world(Map{}, world);
    const CameraConfig cam;
    const Pose pose{{0.0, 0.0}, 0.0};
    const Vec2 eye = camera_position(pose, cam);
    auto at = [&](double bearing, double d) { return eye + d * unit(bearing); };
    CHECK(object_visibility(pose, at(0.0, 1.0), world, cam) == Visibility::visible);
    // Half the 0.785 rad field of view either side of the heading.
    CHECK(object_visibility(pose, at(0.38, 1.0), world, cam) == Visibility::visible);
    CHECK(object_visibility(pose, at(-0.38, 1.0), world, cam) == Visibility::visible);
    CHECK(object_visibility(pose, at(0.40, 1.0), world, cam) == Visibility::outside_view);
    CHECK(object_visibility(pose, at(-0.40, 1.0), world, cam) == Visibility::outside_view);
    CHECK(object_visibility(pose, at(std::numbers::pi, 0.5), world, cam) ==
          Visibility::outside_view);
    // Range.
    CHECK(object_visibility(pose, at(0.0, 1.49), world, cam) == Visibility::visible);
    CHECK(object_visibility(pose, at(0.0, 1.51), world, cam) == Visibility::too_far);
    // A small box on the line of sight hides the object; one beside it does not.
    World boxed;
    boxed.assign({make_rectangle({0.6, 0.0}, 0.1, 0.1, 0.3)});
    CHECK(object_visibility(pose, at(0.0, 1.0), boxed, cam) == Visibility::occluded);
    World beside;
    beside.assign({make_rectangle({0.6, 0.2}, 0.1, 0.1, 0.3)});
    CHECK(object_visibility(pose, at(0.0, 1.0), beside, cam) == Visibility::visible);
    // A wall hides what lies behind it.
    World wall;
    wall.assign({make_segment({0.5, -1.0}, {0.5, 1.0})});
    CHECK(object_visibility(pose, at(0.0, 1.0), wall, cam) == Visibility::occluded);
    maskrl::Rng rng(1);
    CHECK_FALSE(detect(pose, at(0.0, 1.0), wall, cam, rng));
}

TEST_CASE("camera: the position comes from bearing and apparent size") {
    World world;
    build_world(Map{}, world);
    const Pose pose{{-0.3, 0.2}, 0.7};
    const Vec2 duck = camera_position(pose, CameraConfig{}) + 1.2 * unit(0.7 + 0.2);
    CameraConfig exact;
    exact.bearing_noise = 0.0;
    exact.size_noise = 0.0;
    maskrl::Rng rng(2);
    const auto det = detect(pose, duck, world, exact, rng);
    REQUIRE(det);
    CHECK(det->bearing == doctest::Approx(0.2));
    CHECK(det->apparent_size == doctest::Approx(2.0 * std::asin(0.04 / 1.2)));
    CHECK(length(det->position - duck) < 1e-9);
    // With the default noise: the single-frame error grows with the distance, about
    // size_noise x d = 0.12 m here; the 1/d^2-weighted mean of 400 frames is far better.
    const CameraConfig noisy;
    ObjectEstimate fused;
    double err2 = 0.0;
    const int n = 400;
    for (int k = 0; k < n; ++k) {
        const auto d = detect(pose, duck, world, noisy, rng);
        REQUIRE(d);
        err2 += length_squared(d->position - duck);
        fused.add(*d);
    }
    const double rms = std::sqrt(err2 / n);
    CHECK(rms > 0.08);
    CHECK(rms < 0.18);
    CHECK(length(fused.position() - duck) < 0.03);  // about 0.12 / sqrt(400) = 0.006, and bias
    CHECK(fused.count() == n);
}

TEST_CASE("search: a scripted driver finds a duck in the open, the same way every time") {
    // No obstacles; the duck three cells away, behind the robot.
    SearchTask task;
    task.map.robot_cell = {1, 3};
    task.map.robot_yaw = std::numbers::pi;
    task.map.target_cell = {5, 3};
    task.duck = task.map.target();
    // Turn towards the target, then go, within what the mask allows.
    auto driver = [](std::span<const float> obs, maskrl::Mask<5> mask) {
        const float* now = obs.data() + NavEnv::frame_size;
        const float angle = now[NavEnv::angle_index] * static_cast<float>(std::numbers::pi);
        const float left = now[NavEnv::wheel_left_index], right = now[NavEnv::wheel_right_index];
        int wanted = no_action;
        if (std::abs(angle) > 0.3f) {  // turn in place at half speed
            const float turn = right - left;
            if (angle > 0 ? turn < 0.5f : turn > -0.5f)
                wanted = angle > 0 ? turn_left : turn_right;
            else if (left + right > 0.1f)
                wanted = backward;
        } else if (left != right) {
            wanted = left < right ? turn_right : turn_left;
        } else if (left < 1.0f) {
            wanted = forward;
        }
        return mask[wanted] ? wanted : no_action;
    };
    SearchTrace trace;
    const SearchResult a = run_search(task, 11, driver, {}, &trace);
    CHECK(a.success);
    CHECK(a.first_detection_step >= 0);
    CHECK(a.exploration_targets >= 1);
    CHECK(a.steps < 20'000);
    CHECK(a.explored_fraction > 0.0);
    REQUIRE(trace.first_detection);
    CHECK(trace.estimate);
    CHECK(length(trace.path.back() - task.duck) < 0.1);
    const SearchResult b = run_search(task, 11, driver);
    CHECK(b.steps == a.steps);
    CHECK(b.explored_fraction == a.explored_fraction);
    const std::string svg = render_search_svg(task, trace, "test");
    CHECK(svg.find("occupancy map") != std::string::npos);
    CHECK(svg.find("first detection") != std::string::npos);
}
