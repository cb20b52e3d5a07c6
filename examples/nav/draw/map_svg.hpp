#pragma once
/// \file
/// SVG pictures of the navigation task: the arena and its walls, obstacles coloured by kind,
/// the target, the robot (footprint, wheels, bumpers, heading), optionally its sonar rays, a
/// trajectory, an occupancy map under it all and markers over it (the search use case).
/// Returns the document as a string or writes it to a file.

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <maskrl/envs/nav/map.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/envs/nav/robot.hpp>

#include "search/occupancy.hpp"

namespace nav_example {

using namespace maskrl::envs::nav;
using maskrl::Mask;
using maskrl::Rng;

/// Drawing options.
struct SvgOptions {
    double pixels_per_metre = 160.0;  ///< scale
    bool grid = true;                 ///< draw the 7 x 7 planning grid
    bool legend = true;               ///< draw a legend of obstacle kinds under the arena
    std::string title{};              ///< caption above the legend (empty: none)
};

/// How a marker is drawn.
enum class MarkerShape : std::uint8_t { circle, square, ring };

/// A point of interest drawn over the map (a search's targets, detections and estimates).
struct SvgMarker {
    Vec2 position;                          ///< where (m)
    MarkerShape shape = MarkerShape::circle;  ///< how
    double size = 0.04;                     ///< radius or half side (m)
    std::string_view fill = "#7fd3ff";      ///< fill colour ("none" for none)
    std::string_view stroke = "#1b5f8a";    ///< outline colour
    std::string_view label{};               ///< legend entry (the first marker of a label)
};

/// A line drawn over the map (e.g. from a detection to its estimate).
struct SvgSegment {
    Vec2 from;                            ///< start (m)
    Vec2 to;                              ///< end (m)
    std::string_view stroke = "#b000b0";  ///< colour
};

/// Colours of the occupancy map's three states, as in the paper's Fig. 4 (black unknown,
/// white free, red obstacle).
inline constexpr std::string_view occupancy_unknown_colour = "#262626";
inline constexpr std::string_view occupancy_free_colour = "#fbfbfb";
inline constexpr std::string_view occupancy_obstacle_colour = "#e0302a";

/// What to draw on top of a map.
struct SvgLayers {
    std::optional<Pose> robot{};         ///< robot pose; the map's start pose when empty
    std::span<const Vec2> trajectory{};  ///< robot path, drawn as a polyline
    /// Sonar echoes at the robot pose: each sonar's axis drawn to its echo (or faint to 1 m).
    const std::array<SonarEcho, sonar_count>* sonar = nullptr;
    /// An occupancy map drawn over the floor (obstacles then drawn as outlines only).
    const OccupancyGrid* occupancy = nullptr;
    /// Whether to draw the map's target (a search has no target of its own).
    bool target = true;
    /// Points of interest, drawn over the trajectory.
    std::span<const SvgMarker> markers{};
    /// Lines, drawn under the markers.
    std::span<const SvgSegment> segments{};
};

/// Fill colour of an obstacle kind (distinct per kind).
constexpr std::string_view obstacle_colour(ObstacleKind kind) {
    constexpr std::array<std::string_view, obstacle_kind_count> colours = {
        "#3b6fb6", "#f08a24", "#3a9a4a", "#8a5cc2", "#d04545"};
    return colours[static_cast<std::size_t>(kind)];
}

namespace detail {

/// Builds an SVG document in arena coordinates (metres, y up) mapped to pixels.
class SvgWriter {
  public:
    explicit SvgWriter(double scale) : scale_(scale) {}

    double px(double x) const { return (x + margin_extent) * scale_; }
    double py(double y) const { return (margin_extent - y) * scale_; }
    double len(double d) const { return d * scale_; }
    double metres_x(double px_x) const { return px_x / scale_ - margin_extent; }
    double metres_y(double px_y) const { return margin_extent - px_y / scale_; }

    void raw(std::string_view s) { out_.append(s); }

    template <class... Args>
    void print(const char* format, Args... args) {
        char buffer[512];
        const int n = std::snprintf(buffer, sizeof buffer, format, args...);
        if (n > 0)
            out_.append(buffer, static_cast<std::size_t>(std::min<int>(n, sizeof buffer - 1)));
    }

    void polygon(const Vec2* v, int n, std::string_view fill, std::string_view stroke,
                 double stroke_px) {
        raw("<polygon points=\"");
        for (int i = 0; i < n; ++i) print("%.2f,%.2f ", px(v[i].x), py(v[i].y));
        print("\" fill=\"%.*s\" stroke=\"%.*s\" stroke-width=\"%.2f\"/>\n",
              static_cast<int>(fill.size()), fill.data(), static_cast<int>(stroke.size()),
              stroke.data(), stroke_px);
    }

    void circle(Vec2 c, double r, std::string_view fill, std::string_view stroke, double stroke_px,
                std::string_view extra = "") {
        print(
            "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"%.2f\" fill=\"%.*s\" stroke=\"%.*s\" "
            "stroke-width=\"%.2f\" %.*s/>\n",
            px(c.x), py(c.y), len(r), static_cast<int>(fill.size()), fill.data(),
            static_cast<int>(stroke.size()), stroke.data(), stroke_px,
            static_cast<int>(extra.size()), extra.data());
    }

    void line(Vec2 a, Vec2 b, std::string_view stroke, double stroke_px,
              std::string_view extra = "") {
        print(
            "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" stroke=\"%.*s\" "
            "stroke-width=\"%.2f\" %.*s/>\n",
            px(a.x), py(a.y), px(b.x), py(b.y), static_cast<int>(stroke.size()), stroke.data(),
            stroke_px, static_cast<int>(extra.size()), extra.data());
    }

    void shape(const Shape& s, std::string_view fill, std::string_view stroke) {
        switch (s.kind) {
            case ShapeKind::rectangle:
                polygon(s.vertices.data(), 4, fill, stroke, 1.0);
                break;
            case ShapeKind::circle:
                circle(s.center, s.radius, fill, stroke, 1.0);
                break;
            case ShapeKind::segment:
                line(s.vertices[0], s.vertices[1], stroke, 3.0, "stroke-linecap=\"square\"");
                break;
        }
    }

    std::string take() { return std::move(out_); }

    /// Metres shown beyond the arena on each side.
    static constexpr double margin_extent = arena_half + 0.1;

  private:
    double scale_;
    std::string out_;
};

/// Draws marker `m` at `at` (its own position, or a legend slot).
inline void draw_marker(SvgWriter& w, const SvgMarker& m, Vec2 at) {
    switch (m.shape) {
        case MarkerShape::circle:
            w.circle(at, m.size, m.fill, m.stroke, 1.2);
            break;
        case MarkerShape::ring:
            w.circle(at, m.size, "none", m.stroke, 2.0);
            break;
        case MarkerShape::square: {
            const std::array<Vec2, 4> v = {Vec2{at.x - m.size, at.y - m.size},
                                           Vec2{at.x + m.size, at.y - m.size},
                                           Vec2{at.x + m.size, at.y + m.size},
                                           Vec2{at.x - m.size, at.y + m.size}};
            w.polygon(v.data(), 4, m.fill, m.stroke, 1.2);
            break;
        }
    }
}

/// Draws the occupancy map: one rectangle per run of equal cells along a row.
inline void draw_occupancy(SvgWriter& w, const OccupancyGrid& grid) {
    const double h = grid.cell_size();
    for (int row = 0; row < grid.size(); ++row) {
        int col = 0;
        while (col < grid.size()) {
            const CellState state = grid.state(GridCell{col, row});
            int end = col + 1;
            while (end < grid.size() && grid.state(GridCell{end, row}) == state) ++end;
            const std::string_view colour = state == CellState::unknown ? occupancy_unknown_colour
                                            : state == CellState::free  ? occupancy_free_colour
                                                                        : occupancy_obstacle_colour;
            const Vec2 top_left = grid.center({col, row}) - Vec2{0.5 * h, -0.5 * h};
            w.print(
                "<rect x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\" "
                "fill=\"%.*s\" shape-rendering=\"crispEdges\"/>\n",
                w.px(top_left.x), w.py(top_left.y), w.len(h * (end - col)), w.len(h),
                static_cast<int>(colour.size()), colour.data());
            col = end;
        }
    }
}

}  // namespace detail

/// An SVG picture of `map` with the given layers.
inline std::string render_svg(const Map& map, const SvgLayers& layers = {},
                              const SvgOptions& options = {}) {
    detail::SvgWriter w(options.pixels_per_metre);
    const double side = w.len(2.0 * detail::SvgWriter::margin_extent);
    std::vector<const SvgMarker*> marker_legend;
    for (const SvgMarker& m : layers.markers) {
        const bool listed = std::any_of(marker_legend.begin(), marker_legend.end(),
                                        [&](const SvgMarker* l) { return l->label == m.label; });
        if (!m.label.empty() && !listed) marker_legend.push_back(&m);
    }
    const double marker_legend_height = marker_legend.empty() ? 0.0 : 22.0;
    const double legend_height =
        (options.legend || !options.title.empty() ? 44.0 : 0.0) + marker_legend_height;
    w.print(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
        "viewBox=\"0 0 %.0f %.0f\" font-family=\"sans-serif\" font-size=\"12\">\n",
        side, side + legend_height, side, side + legend_height);
    w.print("<rect x=\"0\" y=\"0\" width=\"%.0f\" height=\"%.0f\" fill=\"white\"/>\n", side,
            side + legend_height);
    // Floor.
    const double h = arena_half;
    const std::array<Vec2, 4> floor = {Vec2{-h, -h}, Vec2{h, -h}, Vec2{h, h}, Vec2{-h, h}};
    w.polygon(floor.data(), 4, "#f4f1ea", "none", 0.0);
    if (options.grid) {
        for (int k = 0; k <= Grid::size; ++k) {
            const double g = Grid::origin_x + Grid::cell_size * k;
            w.line({g, -1.75}, {g, 1.75}, "#d8d2c4", 0.8, "stroke-dasharray=\"3,3\"");
            w.line({-1.75, g}, {1.75, g}, "#d8d2c4", 0.8, "stroke-dasharray=\"3,3\"");
        }
    }
    if (layers.occupancy) detail::draw_occupancy(w, *layers.occupancy);
    // Walls and obstacles (outlines only over an occupancy map, which they would hide).
    const std::vector<Shape> shapes = map_shapes(map);
    for (const Shape& s : shapes)
        if (s.kind == ShapeKind::segment) w.shape(s, "none", "#444444");
    std::vector<Shape> parts;
    for (const Obstacle& o : map.obstacles) {
        parts.clear();
        append_shapes(o, parts);
        for (const Shape& s : parts)
            w.shape(s, layers.occupancy ? "none" : obstacle_colour(o.kind),
                    layers.occupancy ? "#7fb2ff" : "#222222");
    }
    // Target: its cell centre and the 0.1 m reach circle.
    if (layers.target) {
        const Vec2 target = map.target();
        w.circle(target, 0.1, "none", "#c79a00", 1.5, "stroke-dasharray=\"4,3\"");
        w.circle(target, 0.035, "#ffcc00", "#8a6a00", 1.0);
    }
    // Trajectory.
    if (!layers.trajectory.empty()) {
        w.raw(
            "<polyline fill=\"none\" stroke=\"#1b7fd1\" stroke-width=\"1.5\" "
            "stroke-opacity=\"0.8\" points=\"");
        for (Vec2 p : layers.trajectory) w.print("%.2f,%.2f ", w.px(p.x), w.py(p.y));
        w.raw("\"/>\n");
    }
    for (const SvgSegment& seg : layers.segments)
        w.line(seg.from, seg.to, seg.stroke, 1.5, "stroke-dasharray=\"5,3\"");
    for (const SvgMarker& m : layers.markers) detail::draw_marker(w, m, m.position);
    // Robot.
    const Pose pose = layers.robot.value_or(map.robot_pose());
    const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
    auto to_world = [&](Vec2 local) { return pose.position + rotate(local, c, s); };
    if (layers.sonar) {
        const Vec2 origin = to_world(sonar_origin);
        for (int i = 0; i < sonar_count; ++i) {
            const SonarEcho& e = (*layers.sonar)[static_cast<std::size_t>(i)];
            const Vec2 dir = rotate(unit(sonar_yaw(i)), c, s);
            if (e.echo) {
                w.line(origin, origin + e.distance * dir, "#1a9e5a", 1.2);
                w.circle(origin + e.distance * dir, 0.012, "#1a9e5a", "none", 0.0);
            } else {
                w.line(origin, origin + sonar_range * dir, "#9aa0a6", 0.6,
                       "stroke-dasharray=\"2,3\"");
            }
        }
    }
    const RobotShape robot = robot_shape(pose);
    w.polygon(robot.body.data(), 4, "#c9ccd1", "#333333", 1.0);
    const double wl = 0.04, ww = 0.01, wy = 0.06;  // wheels: 0.08 x 0.02 at y = +-0.06
    for (double side_y : {wy, -wy}) {
        const std::array<Vec2, 4> wheel = {to_world({-wl, side_y - ww}),
                                           to_world({wl, side_y - ww}), to_world({wl, side_y + ww}),
                                           to_world({-wl, side_y + ww})};
        w.polygon(wheel.data(), 4, "#222222", "none", 0.0);
    }
    const std::string cap = "stroke-linecap=\"round\" stroke-opacity=\"0.85\"";
    w.line(robot.bumper_left[0], robot.bumper_left[1], "#e0a030", w.len(2 * bumper_radius), cap);
    w.line(robot.bumper_right[0], robot.bumper_right[1], "#e0a030", w.len(2 * bumper_radius), cap);
    w.line(pose.position, to_world({0.09, 0.0}), "#b00020", 1.5);
    // Legend and caption.
    if (options.legend) {
        double x = 10.0;
        const double y = side + 8.0;
        for (int k = 0; k < obstacle_kind_count; ++k) {
            const auto kind = static_cast<ObstacleKind>(k);
            const std::string_view colour = obstacle_colour(kind), name = to_string(kind);
            w.print(
                "<rect x=\"%.0f\" y=\"%.0f\" width=\"12\" height=\"12\" fill=\"%.*s\" "
                "stroke=\"#222222\"/>\n",
                x, y, static_cast<int>(colour.size()), colour.data());
            w.print("<text x=\"%.0f\" y=\"%.0f\">%.*s</text>\n", x + 16.0, y + 10.5,
                    static_cast<int>(name.size()), name.data());
            x += 26.0 + 7.0 * static_cast<double>(name.size());
        }
        if (layers.target)
            w.print(
                "<circle cx=\"%.0f\" cy=\"%.0f\" r=\"5\" fill=\"#ffcc00\" "
                "stroke=\"#8a6a00\"/><text x=\"%.0f\" y=\"%.0f\">target</text>\n",
                x + 6.0, y + 6.0, x + 16.0, y + 10.5);
    }
    if (!marker_legend.empty()) {
        double x = 10.0;
        const double y = side + (options.legend ? 30.0 : 8.0);
        for (const SvgMarker* m : marker_legend) {
            SvgMarker icon = *m;
            icon.size = std::min(m->size, 0.035);
            detail::draw_marker(w, icon, {w.metres_x(x + 6.0), w.metres_y(y + 6.0)});
            w.print("<text x=\"%.0f\" y=\"%.0f\">%.*s</text>\n", x + 16.0, y + 10.5,
                    static_cast<int>(m->label.size()), m->label.data());
            x += 30.0 + 7.0 * static_cast<double>(m->label.size());
        }
    }
    if (!options.title.empty()) {
        w.print("<text x=\"10\" y=\"%.0f\">", side + 36.0 + marker_legend_height);
        for (char ch : options.title) {
            if (ch == '<')
                w.raw("&lt;");
            else if (ch == '>')
                w.raw("&gt;");
            else if (ch == '&')
                w.raw("&amp;");
            else
                w.raw(std::string_view(&ch, 1));
        }
        w.raw("</text>\n");
    }
    w.raw("</svg>\n");
    return w.take();
}

/// An SVG picture of the environment's current state: its map, the robot where it is now with
/// its sonar rays, and an optional trajectory.
inline std::string render_svg(const NavEnv& env, std::span<const Vec2> trajectory = {},
                              const SvgOptions& options = {}) {
    SvgLayers layers;
    layers.robot = env.pose();
    layers.trajectory = trajectory;
    layers.sonar = &env.sonar_echoes();
    return render_svg(env.map(), layers, options);
}

/// Several SVG documents of the same height (from render_svg) side by side in one document,
/// each `width` pixels wide.
inline std::string svg_side_by_side(std::span<const std::string> documents, double width,
                                    double height) {
    std::string out;
    char head[256];
    std::snprintf(head, sizeof head,
                  "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
                  "viewBox=\"0 0 %.0f %.0f\">\n",
                  width * static_cast<double>(documents.size()), height,
                  width * static_cast<double>(documents.size()), height);
    out += head;
    for (std::size_t k = 0; k < documents.size(); ++k) {
        const std::string& doc = documents[k];
        const std::size_t open = doc.find("<svg ");
        if (open == std::string::npos) continue;
        std::snprintf(head, sizeof head, "<svg x=\"%.0f\" y=\"0\" ",
                      width * static_cast<double>(k));
        out.append(doc, 0, open);
        out += head;
        out.append(doc, open + 5, std::string::npos);
    }
    out += "</svg>\n";
    return out;
}

}  // namespace nav_example
