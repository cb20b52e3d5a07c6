// SVG pictures of the navigation task. With MASKRL_WRITE_DOCS_IMAGES set (to 1, or to a
// folder), also writes the pictures of docs/nav-env.md (default folder: docs/img).

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <maskrl/envs/nav/nav_env.hpp>

#include "draw/map_svg.hpp"
#include "files.hpp"

using namespace maskrl::envs::nav;
using namespace nav_example;

namespace {

int count(const std::string& text, const std::string& what) {
    int n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1))
        ++n;
    return n;
}

// A hand-written driver for the pictures: turn towards the target, go forward when facing it,
// within what the advanced mask allows.
int heading_policy(const NavEnv& env) {
    const maskrl::Mask<5> mask = env.action_mask();
    const double angle = env.target_angle();
    const WheelSpeeds w = env.wheel_speeds();
    int wanted = no_action;
    if (std::abs(angle) > 0.3) {
        const bool turning_right_way =
            angle > 0 ? w.right - w.left >= 0.5 : w.left - w.right >= 0.5;
        wanted = turning_right_way ? no_action : (angle > 0 ? turn_left : turn_right);
    } else if (w.left < 1.0 || w.right < 1.0) {
        wanted = w.left != w.right ? (w.left < w.right ? turn_right : turn_left) : forward;
    }
    if (mask[wanted]) return wanted;
    for (int a : {backward, turn_left, turn_right, forward})
        if (mask[a]) return a;
    return no_action;
}

}  // namespace

TEST_CASE("nav svg: a map picture holds walls, obstacles, target and robot") {
    maskrl::Rng rng(8);
    const Map map = make_map({MapKind::corridor, 4, 3, 3}, rng);
    std::vector<Vec2> path = {{0, -1.5}, {0, -1.2}, {0.2, -1.0}};
    SvgLayers layers;
    layers.trajectory = path;
    const std::string svg = render_svg(map, layers, {.title = "corridor <4>"});
    CHECK(svg.rfind("<svg", 0) == 0);
    CHECK(svg.find("</svg>") != std::string::npos);
    CHECK(count(svg, "<polyline") == 1);
    CHECK(svg.find("corridor &lt;4&gt;") != std::string::npos);
    REQUIRE(map.obstacles.size() == 4);
    const ObstacleKind kind = map.obstacles[0].kind;
    std::vector<Shape> parts;
    for (const Obstacle& o : map.obstacles)
        if (o.kind == kind) append_shapes(o, parts);
    // One filled shape per part, plus the legend's swatch.
    CHECK(count(svg, "fill=\"" + std::string(obstacle_colour(kind)) + "\"") ==
          static_cast<int>(parts.size()) + 1);
    CHECK(count(svg, "stroke=\"#444444\"") == 6);  // four arena walls, two corridor walls

    NavEnv env;
    std::array<float, NavEnv::observation_size> obs{};
    env.reset(map, 1, obs);
    const std::string live = render_svg(env);
    CHECK(count(live, "#1a9e5a") + count(live, "#9aa0a6") >= sonar_count);
}

TEST_CASE("nav svg: documentation pictures (MASKRL_WRITE_DOCS_IMAGES)") {
    const char* flag = std::getenv("MASKRL_WRITE_DOCS_IMAGES");
    if (flag == nullptr || *flag == '\0') {
        MESSAGE("skipped: MASKRL_WRITE_DOCS_IMAGES is not set (it writes the docs' pictures)");
        return;
    }
    const std::string value = flag;
    const std::filesystem::path folder =
        value == "1" ? std::filesystem::path(MASKRL_SOURCE_DIR) / "docs" / "img"
                     : std::filesystem::path(value);
    struct Picture {
        const char* file;
        Difficulty difficulty;
        std::uint64_t seed;
        const char* title;
    };
    const std::vector<Picture> pictures = {
        {"map-random-25.svg",
         {MapKind::random, 25, 10, 12},
         3,
         "Random map: 25 obstacles, target 10..12 cells away (path of a simple driver)"},
        {"map-corridor-2.svg",
         {MapKind::corridor, 2, 2, 2},
         1,
         "Corridor map, 2 obstacles (one row), target 2 cells away"},
        {"map-corridor-4.svg",
         {MapKind::corridor, 4, 3, 3},
         2,
         "Corridor map, 4 obstacles (two rows), target 3 cells away"},
        {"map-corridor-10.svg",
         {MapKind::corridor, 10, 5, 6},
         4,
         "Corridor map, 10 obstacles (five rows), target 6 cells away"},
    };
    for (const Picture& p : pictures) {
        // The first seed (from p.seed on) whose map the simple driver solves, for a full path.
        NavEnv env({.difficulty = p.difficulty});
        std::array<float, NavEnv::observation_size> obs{};
        std::vector<Vec2> path;
        for (std::uint64_t seed = p.seed; seed < p.seed + 40; ++seed) {
            env.reset(seed, obs);
            path.assign(1, env.pose().position);
            for (int k = 0; k < 8000; ++k) {
                const maskrl::StepResult r = env.step(heading_policy(env), obs);
                if (k % 8 == 0) path.push_back(env.pose().position);
                if (r.terminated || r.truncated) break;
            }
            if (env.success()) break;
        }
        path.push_back(env.pose().position);
        const std::string svg = render_svg(env, path, {.title = p.title});
        std::filesystem::create_directories(folder);
        CHECK_NOTHROW(nav_example::write_text_file(folder / p.file, svg));
        MESSAGE("wrote " << (folder / p.file).string() << ": " << to_string(env.episode().outcome)
                         << " after " << env.episode().steps << " steps");
    }
}
