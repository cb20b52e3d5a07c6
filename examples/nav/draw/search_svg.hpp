#pragma once
// A picture of a search (the paper's Fig. 4) from the trace run_search() leaves.

#include <array>
#include <cstdio>
#include <string>
#include <vector>

#include "draw/map_svg.hpp"
#include "search/search.hpp"

namespace nav_example {

/// A picture of a search, like the paper's Fig. 4: on the left the true map with the robot's
/// path, the exploration targets, the robot where it first saw the duck (the dashed line goes
/// to that detection's estimate), the final estimate and the duck; on the right the occupancy
/// map the robot built (black unknown, white free, red obstacle, the true obstacles outlined in
/// blue) with the same path and targets.
inline std::string render_search_svg(const SearchTask& task, const SearchTrace& trace,
                                     const std::string& title, SvgOptions options = {}) {
    std::vector<SvgMarker> markers;
    for (const SearchTrace::Target& t : trace.targets)
        markers.push_back({t.target.position, MarkerShape::square, 0.03,
                           t.target.frontier ? "#7fd3ff" : "#c8c8c8", "#1b5f8a",
                           t.target.frontier ? "exploration target" : "looking around"});
    std::vector<SvgSegment> segments;
    if (trace.first_detection) {
        const SearchTrace::FirstDetection& d = *trace.first_detection;
        segments.push_back({d.detection.camera, d.detection.position, "#b000b0"});
        markers.push_back(
            {d.robot.position, MarkerShape::ring, 0.09, "none", "#12a04a", "first detection"});
    }
    markers.push_back({task.duck, MarkerShape::circle, 0.04, "#ffd21f", "#8a6a00", "duck"});
    if (trace.estimate)
        markers.push_back(
            {*trace.estimate, MarkerShape::square, 0.035, "none", "#b000b0", "estimate"});
    SvgLayers layers;
    layers.robot = trace.final_pose;
    layers.trajectory = trace.path;
    layers.target = false;
    layers.markers = markers;
    layers.segments = segments;
    options.title = title;
    const std::string truth = render_svg(task.map, layers, options);
    layers.occupancy = &trace.occupancy;
    options.title = "the occupancy map the robot built from its sonars";
    const std::string built = render_svg(task.map, layers, options);
    // Both panels have the same size; read it from the first document's header.
    double width = 0.0, height = 0.0;
    std::sscanf(truth.c_str(),
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%lf\" height=\"%lf\"", &width,
                &height);
    const std::array<std::string, 2> panels = {truth, built};
    return svg_side_by_side(panels, width, height);
}

}  // namespace nav_example
