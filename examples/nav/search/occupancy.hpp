#pragma once
/// \file
/// An occupancy map of the arena built from the 13 sonars and the robot's pose only, for the
/// search use case of Tsampazis et al. (section 3.4): a log-odds grid of square cells finer than
/// the 0.5 m planning grid, each unknown, free or obstacle. Each step every sonar's four rays
/// are traced through the grid: an echo makes the cells before it freer and the cell it comes
/// from more occupied; a missing echo (reading 100) clears only a short stretch, and never
/// erases obstacle evidence, because the sonars miss surfaces met obliquely (docs/SEARCH.md).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include <maskrl/envs/nav/constants.hpp>
#include <maskrl/envs/nav/geometry.hpp>
#include <maskrl/envs/nav/map.hpp>
#include <maskrl/envs/nav/robot.hpp>

namespace nav_example {

using namespace maskrl::envs::nav;
using maskrl::Mask;
using maskrl::Rng;

/// What the map says of a cell.
enum class CellState : std::uint8_t { unknown, free, obstacle };

/// The sensor model of the occupancy map (log-odds increments and thresholds).
struct OccupancyConfig {
    double cell_size = 0.05;         ///< side of a cell (m); the arena must hold a whole number
    double hit = 0.9;                ///< added to the cell an echo comes from
    double pass = -0.4;              ///< added to the cells an echoing ray crossed before its echo
    double miss = -0.2;              ///< added along a ray without echo, up to `miss_range`
    double miss_range = 0.4;         ///< how far (m) a missing echo clears
    double log_odds_min = -4;        ///< clamp: a cell never becomes so sure it cannot change again
    double log_odds_max = 4;         ///< clamp
    double free_below = -0.3;        ///< log-odds at or below this: free (one pass, or two misses)
    double obstacle_above = 0.6;     ///< log-odds at or above this: obstacle (one hit)
    double no_echo_reading = 99.5;   ///< readings (cm) at or above this count as no echo
    double footprint_radius = 0.06;  ///< cells within this of the robot origin are free (m)
};

/// A cell of the occupancy grid: column along +x from the -x wall, row along -y from the +y
/// wall (the planning grid's convention).
struct GridCell {
    int col = 0;  ///< column
    int row = 0;  ///< row
    /// Exact equality.
    constexpr bool operator==(const GridCell&) const = default;
};

/// The occupancy grid over the whole arena, [-1.8, 1.8]^2. Updating allocates nothing.
class OccupancyGrid {
  public:
    /// An all-unknown grid.
    explicit OccupancyGrid(OccupancyConfig config = {})
        : config_(config),
          size_(static_cast<int>(std::lround(2.0 * arena_half / config.cell_size))),
          log_odds_(static_cast<std::size_t>(size_ * size_), 0.0f),
          stamp_(static_cast<std::size_t>(size_ * size_), 0u) {}

    /// The sensor model.
    const OccupancyConfig& config() const { return config_; }
    /// Cells per side.
    int size() const { return size_; }
    /// Cells in all.
    int cell_count() const { return size_ * size_; }
    /// Side of a cell (m).
    double cell_size() const { return config_.cell_size; }
    /// Flat index of a cell.
    int index(GridCell c) const { return c.row * size_ + c.col; }
    /// The cell of a flat index.
    GridCell cell(int index) const { return {index % size_, index / size_}; }
    /// Whether the cell lies in the grid.
    bool contains(GridCell c) const {
        return c.col >= 0 && c.row >= 0 && c.col < size_ && c.row < size_;
    }
    /// The cell holding point `p` (clamped into the grid).
    GridCell cell_of(Vec2 p) const {
        const auto clamp = [this](double v) {
            return std::clamp(static_cast<int>(std::floor(v / config_.cell_size)), 0, size_ - 1);
        };
        return {clamp(p.x + arena_half), clamp(arena_half - p.y)};
    }
    /// Centre of a cell (m).
    Vec2 center(GridCell c) const {
        return {-arena_half + (c.col + 0.5) * config_.cell_size,
                arena_half - (c.row + 0.5) * config_.cell_size};
    }

    /// Log-odds of occupancy of a cell (0: unknown, no evidence either way).
    double log_odds(GridCell c) const { return log_odds_[static_cast<std::size_t>(index(c))]; }
    /// What the map says of a cell.
    CellState state(GridCell c) const { return state_of(log_odds(c)); }
    /// What the map says of the cell with flat index `i`.
    CellState state(int i) const { return state_of(log_odds_[static_cast<std::size_t>(i)]); }
    /// Adds `delta` to a cell's log-odds, within the clamp (for tests and other sensors).
    void add(GridCell c, double delta) { add_at(index(c), delta); }

    /// The whole sonar update of one step: the robot's footprint is free, then each sonar's
    /// reading (cm, as the agent sees it) is traced from the sonars' mounting point.
    void update(const Pose& pose, const SonarReadings& readings) {
        mark_footprint(pose);
        for (int i = 0; i < sonar_count; ++i)
            update_sonar(pose, i, readings[static_cast<std::size_t>(i)]);
    }

    /// Cells within `footprint_radius` of the robot origin become certainly free: the robot
    /// stands there.
    void mark_footprint(const Pose& pose) {
        const double r = config_.footprint_radius;
        const GridCell lo = cell_of({pose.position.x - r, pose.position.y + r});
        const GridCell hi = cell_of({pose.position.x + r, pose.position.y - r});
        for (int row = lo.row; row <= hi.row; ++row)
            for (int col = lo.col; col <= hi.col; ++col)
                if (length_squared(center({col, row}) - pose.position) <= r * r)
                    log_odds_[static_cast<std::size_t>(index({col, row}))] =
                        static_cast<float>(config_.log_odds_min);
    }

    /// One sonar's reading along its four rays. With an echo at range d: the cell at d on each
    /// ray gets `hit`, the cells each ray crossed before it `pass` (a cell is updated once per
    /// sonar, and a hit wins over a pass). Without one: the cells within `miss_range` get
    /// `miss`, but only while their log-odds are not positive.
    void update_sonar(const Pose& pose, int sonar, float reading) {
        const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
        const Vec2 origin = pose.position + rotate(sonar_origin, c, s);
        const bool echo = reading < config_.no_echo_reading;
        const double range = echo ? sonar_distance(reading) : config_.miss_range;
        ++current_stamp_;
        std::array<Vec2, sonar_rays> dirs{};
        for (int j = 0; j < sonar_rays; ++j) {
            const double offset = -0.5 * sonar_aperture + sonar_aperture * j / (sonar_rays - 1);
            dirs[static_cast<std::size_t>(j)] = unit(pose.yaw + sonar_yaw(sonar) + offset);
        }
        if (echo) {
            for (const Vec2 d : dirs) {
                const Vec2 end = origin + range * d;
                if (!inside_arena(end)) continue;
                const int i = index(cell_of(end));
                if (stamp_[static_cast<std::size_t>(i)] == current_stamp_) continue;
                stamp_[static_cast<std::size_t>(i)] = current_stamp_;
                add_at(i, config_.hit);
            }
        }
        for (const Vec2 d : dirs) {
            for_each_cell_on_ray(origin, d, range, [&](int i) {
                if (stamp_[static_cast<std::size_t>(i)] == current_stamp_) return;
                stamp_[static_cast<std::size_t>(i)] = current_stamp_;
                if (echo)
                    add_at(i, config_.pass);
                else if (log_odds_[static_cast<std::size_t>(i)] <= 0.0f)
                    add_at(i, config_.miss);
            });
        }
    }

    /// Calls `visit(flat index)` for each cell the segment origin + t d, 0 <= t < length, passes
    /// through before the cell holding its end point (grid walk, Amanatides-Woo); stops at the
    /// grid's edge.
    template <class Visit>
    void for_each_cell_on_ray(Vec2 origin, Vec2 d, double length, Visit&& visit) const {
        const double h = config_.cell_size;
        GridCell at = cell_of(origin);
        const GridCell end = cell_of(origin + length * d);
        const double inf = std::numeric_limits<double>::infinity();
        const int step_col = d.x > 0 ? 1 : -1, step_row = d.y > 0 ? -1 : 1;
        double next_x = inf, next_y = inf, dt_x = inf, dt_y = inf;
        if (d.x != 0.0) {
            const double bx = -arena_half + h * (d.x > 0 ? at.col + 1 : at.col);
            next_x = (bx - origin.x) / d.x;
            dt_x = h / std::abs(d.x);
        }
        if (d.y != 0.0) {
            const double by = arena_half - h * (d.y > 0 ? at.row : at.row + 1);
            next_y = (by - origin.y) / d.y;
            dt_y = h / std::abs(d.y);
        }
        for (;;) {
            if (at == end) return;
            visit(index(at));
            if (std::min(next_x, next_y) >= length) return;
            if (next_x < next_y) {
                at.col += step_col;
                next_x += dt_x;
            } else {
                at.row += step_row;
                next_y += dt_y;
            }
            if (!contains(at)) return;
        }
    }

  private:
    CellState state_of(double l) const {
        if (l <= config_.free_below) return CellState::free;
        if (l >= config_.obstacle_above) return CellState::obstacle;
        return CellState::unknown;
    }

    static bool inside_arena(Vec2 p) {
        return std::abs(p.x) <= arena_half && std::abs(p.y) <= arena_half;
    }

    void add_at(int i, double delta) {
        float& l = log_odds_[static_cast<std::size_t>(i)];
        l = static_cast<float>(std::clamp(l + delta, config_.log_odds_min, config_.log_odds_max));
    }

    OccupancyConfig config_;
    int size_ = 0;
    std::vector<float> log_odds_;       // size x size, row-major
    std::vector<std::uint32_t> stamp_;  // last sonar update that touched each cell
    std::uint32_t current_stamp_ = 0;
};

/// The fraction of the arena's truly free cells (cell centre outside every shape of `world`)
/// that `grid` no longer calls unknown: how much of the floor the robot has mapped.
inline double explored_fraction(const OccupancyGrid& grid, const World& world) {
    int free_cells = 0, known = 0;
    for (int i = 0; i < grid.cell_count(); ++i) {
        const Vec2 p = grid.center(grid.cell(i));
        bool inside = false;
        const Vec2 r{1e-9, 1e-9};
        world.for_each_shape_near(p - r, p + r, [&](int s) {
            inside = distance_to(world.shapes()[static_cast<std::size_t>(s)], p) == 0.0;
            return !inside;
        });
        if (inside) continue;
        ++free_cells;
        if (grid.state(i) != CellState::unknown) ++known;
    }
    return free_cells > 0 ? static_cast<double>(known) / free_cells : 0.0;
}

}  // namespace nav_example
