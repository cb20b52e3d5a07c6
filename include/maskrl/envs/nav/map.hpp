#pragma once
/// \file
/// Maps of the navigation task: the 25-piece obstacle inventory, random and corridor maps drawn
/// reproducibly from a seed (maskrl::Rng), the static world they make (arena walls, corridor
/// walls, obstacle shapes), and the authors' curriculum stages and evaluation sets.

#include <array>
#include <cstdint>
#include <cstdlib>
#include <numbers>
#include <optional>
#include <string_view>
#include <vector>

#include "maskrl/envs/nav/geometry.hpp"
#include "maskrl/envs/nav/robot.hpp"
#include "maskrl/random.hpp"

namespace maskrl::envs::nav {

/// Half side of the square arena (m): walls along x = +-1.8 and y = +-1.8.
inline constexpr double arena_half = 1.8;
/// x of the corridor map's two walls (m).
inline constexpr double corridor_wall_x = 0.75;

/// The five obstacle kinds.
enum class ObstacleKind : std::uint8_t { long_box, small_box, large_box, chair, jar };
/// Number of obstacle kinds.
inline constexpr int obstacle_kind_count = 5;
/// Pieces in the inventory (five of each kind).
inline constexpr int inventory_size = 25;

/// Name of an obstacle kind ("long_box", ...).
constexpr std::string_view to_string(ObstacleKind kind) {
    constexpr std::array<std::string_view, obstacle_kind_count> names = {
        "long_box", "small_box", "large_box", "chair", "jar"};
    return names[static_cast<std::size_t>(kind)];
}

/// Kind of inventory piece `piece` (0..24): pieces 0..4 are long boxes, 5..9 small boxes, ...
constexpr ObstacleKind inventory_kind(int piece) { return static_cast<ObstacleKind>(piece / 5); }

/// Footprint sizes (m).
inline constexpr Vec2 long_box_size{0.1, 0.4};
inline constexpr Vec2 small_box_size{0.1, 0.1};
inline constexpr Vec2 large_box_size{0.4, 0.4};
inline constexpr Vec2 chair_leg_size{0.03, 0.031};
inline constexpr std::array<Vec2, 4> chair_leg_offsets = {
    {{0.178, 0.170}, {-0.178, 0.170}, {-0.178, -0.185}, {0.178, -0.185}}};
inline constexpr double jar_radius = 0.05;

/// Which map generator.
enum class MapKind : std::uint8_t { random, corridor };

/// Name of a map kind ("random" or "corridor").
constexpr std::string_view to_string(MapKind kind) {
    return kind == MapKind::random ? "random" : "corridor";
}

/// How hard a map is: generator, number of obstacles, target distance range (Manhattan cells).
struct Difficulty {
    MapKind kind = MapKind::random;  ///< generator
    int obstacles = 0;               ///< number of obstacle pieces (corridor: at most this many)
    int target_min = 1;              ///< smallest robot-target Manhattan distance (cells)
    int target_max = 1;              ///< largest robot-target Manhattan distance (cells)
    /// Exact equality.
    constexpr bool operator==(const Difficulty&) const = default;
};

/// A cell of the 7 x 7 planning grid.
struct Cell {
    int col = 0;  ///< 0..6, towards +x
    int row = 0;  ///< 0..6, row 0 at the +y edge
    /// Exact equality.
    constexpr bool operator==(const Cell&) const = default;
    /// Flat index (row * 7 + col).
    constexpr int index() const { return Grid::index(col, row); }
    /// Centre of the cell (m).
    constexpr Vec2 center() const { return Grid::center(col, row); }
};

/// Manhattan distance between two cells.
constexpr int manhattan(Cell a, Cell b) {
    return (a.col > b.col ? a.col - b.col : b.col - a.col) +
           (a.row > b.row ? a.row - b.row : b.row - a.row);
}

/// One placed obstacle piece.
struct Obstacle {
    int piece = 0;                          ///< inventory index 0..24
    ObstacleKind kind = ObstacleKind::jar;  ///< inventory_kind(piece)
    Cell cell;                              ///< the cell it stands in (at its centre)
    double yaw = 0.0;                       ///< random yaw in [-pi, pi)
    /// Position of its centre (m).
    constexpr Vec2 position() const { return cell.center(); }
};

/// A map: where the robot starts, the target, the obstacles, and whether corridor walls stand.
struct Map {
    MapKind kind = MapKind::random;   ///< generator that made it
    Difficulty difficulty;            ///< what it was drawn for
    Cell robot_cell;                  ///< start cell
    double robot_yaw = 0.0;           ///< start heading, uniform in [-pi, pi)
    Cell target_cell;                 ///< target cell
    std::vector<Obstacle> obstacles;  ///< placed pieces

    /// Start pose of the robot.
    Pose robot_pose() const { return {robot_cell.center(), robot_yaw}; }
    /// Target position (m).
    Vec2 target() const { return target_cell.center(); }
    /// Which cells hold an obstacle (flat index).
    std::array<bool, Grid::cell_total> blocked_cells() const {
        std::array<bool, Grid::cell_total> blocked{};
        for (const Obstacle& o : obstacles)
            blocked[static_cast<std::size_t>(o.cell.index())] = true;
        return blocked;
    }
};

/// Appends the shapes that make up `o` (one, or four legs for a chair).
inline void append_shapes(const Obstacle& o, std::vector<Shape>& out) {
    const Vec2 p = o.position();
    switch (o.kind) {
        case ObstacleKind::long_box:
            out.push_back(make_rectangle(p, long_box_size.x, long_box_size.y, o.yaw));
            break;
        case ObstacleKind::small_box:
            out.push_back(make_rectangle(p, small_box_size.x, small_box_size.y, o.yaw));
            break;
        case ObstacleKind::large_box:
            out.push_back(make_rectangle(p, large_box_size.x, large_box_size.y, o.yaw));
            break;
        case ObstacleKind::chair:
            for (Vec2 leg : chair_leg_offsets)
                out.push_back(make_rectangle(p + rotate(leg, o.yaw), chair_leg_size.x,
                                             chair_leg_size.y, o.yaw));
            break;
        case ObstacleKind::jar:
            out.push_back(make_circle(p, jar_radius));
            break;
    }
}

/// Every shape of the map: four arena walls, the corridor walls (corridor maps), obstacles.
inline std::vector<Shape> map_shapes(const Map& map) {
    std::vector<Shape> shapes;
    const double h = arena_half;
    shapes.push_back(make_segment({-h, -h}, {h, -h}));
    shapes.push_back(make_segment({h, -h}, {h, h}));
    shapes.push_back(make_segment({h, h}, {-h, h}));
    shapes.push_back(make_segment({-h, h}, {-h, -h}));
    if (map.kind == MapKind::corridor) {
        shapes.push_back(make_segment({-corridor_wall_x, -h}, {-corridor_wall_x, h}));
        shapes.push_back(make_segment({corridor_wall_x, -h}, {corridor_wall_x, h}));
    }
    for (const Obstacle& o : map.obstacles) append_shapes(o, shapes);
    return shapes;
}

/// Builds the world (shapes and broad phase) of `map` into `world`.
inline void build_world(const Map& map, World& world) { world.assign(map_shapes(map)); }

/// Whether an 8-connected path over cells not in `blocked` links `from` and `to`
/// (breadth-first search).
inline bool path_exists(const std::array<bool, Grid::cell_total>& blocked, Cell from, Cell to) {
    std::array<bool, Grid::cell_total> seen{};
    std::array<int, Grid::cell_total> queue{};
    int head = 0, tail = 0;
    queue[static_cast<std::size_t>(tail++)] = from.index();
    seen[static_cast<std::size_t>(from.index())] = true;
    while (head < tail) {
        const int at = queue[static_cast<std::size_t>(head++)];
        if (at == to.index()) return true;
        const int col = at % Grid::size, row = at / Grid::size;
        for (int dr = -1; dr <= 1; ++dr) {
            for (int dc = -1; dc <= 1; ++dc) {
                const int c = col + dc, r = row + dr;
                if ((dc == 0 && dr == 0) || c < 0 || r < 0 || c >= Grid::size || r >= Grid::size)
                    continue;
                const auto next = static_cast<std::size_t>(Grid::index(c, r));
                if (seen[next] || blocked[next]) continue;
                seen[next] = true;
                queue[static_cast<std::size_t>(tail++)] = static_cast<int>(next);
            }
        }
    }
    return false;
}

namespace detail {

/// Uniform yaw in [-pi, pi).
inline double random_yaw(Rng& rng) { return rng.uniform(-std::numbers::pi, std::numbers::pi); }

/// Draws pieces without replacement from the 25 (a partial Fisher-Yates shuffle).
class PieceBag {
  public:
    PieceBag() {
        for (int i = 0; i < inventory_size; ++i) pieces_[static_cast<std::size_t>(i)] = i;
    }
    /// The next piece; at most 25 draws.
    int draw(Rng& rng) {
        const int k = drawn_ + static_cast<int>(
                                   rng.below(static_cast<std::uint64_t>(inventory_size - drawn_)));
        std::swap(pieces_[static_cast<std::size_t>(drawn_)], pieces_[static_cast<std::size_t>(k)]);
        return pieces_[static_cast<std::size_t>(drawn_++)];
    }

  private:
    std::array<int, inventory_size> pieces_{};
    int drawn_ = 0;
};

inline Cell cell_of_index(int index) { return {index % Grid::size, index / Grid::size}; }

}  // namespace detail

/// A random map: the robot in a uniformly random cell with a random yaw; `obstacles` distinct
/// pieces (without replacement) in random free cells, each with a random yaw; the target in a
/// random free cell at Manhattan distance in [target_min, target_max]. The whole map is drawn
/// again until such a target cell exists and an 8-connected path over free cells links robot
/// and target. The difficulty must admit a map (obstacles <= 25, a reachable distance range).
inline Map random_map(const Difficulty& difficulty, Rng& rng) {
    for (;;) {
        Map map;
        map.kind = MapKind::random;
        map.difficulty = difficulty;
        std::array<bool, Grid::cell_total> used{};  // robot or obstacle
        const int robot = static_cast<int>(rng.below(Grid::cell_total));
        map.robot_cell = detail::cell_of_index(robot);
        map.robot_yaw = detail::random_yaw(rng);
        used[static_cast<std::size_t>(robot)] = true;
        detail::PieceBag bag;
        std::array<int, Grid::cell_total> free_cells{};
        for (int k = 0; k < difficulty.obstacles; ++k) {
            const int piece = bag.draw(rng);
            int free_count = 0;
            for (int c = 0; c < Grid::cell_total; ++c)
                if (!used[static_cast<std::size_t>(c)])
                    free_cells[static_cast<std::size_t>(free_count++)] = c;
            const int cell = free_cells[rng.below(static_cast<std::uint64_t>(free_count))];
            used[static_cast<std::size_t>(cell)] = true;
            map.obstacles.push_back({piece, inventory_kind(piece), detail::cell_of_index(cell),
                                     detail::random_yaw(rng)});
        }
        int candidate_count = 0;
        for (int c = 0; c < Grid::cell_total; ++c) {
            const int d = manhattan(map.robot_cell, detail::cell_of_index(c));
            if (!used[static_cast<std::size_t>(c)] && d >= difficulty.target_min &&
                d <= difficulty.target_max)
                free_cells[static_cast<std::size_t>(candidate_count++)] = c;
        }
        if (candidate_count == 0) continue;
        map.target_cell = detail::cell_of_index(
            free_cells[rng.below(static_cast<std::uint64_t>(candidate_count))]);
        if (path_exists(map.blocked_cells(), map.robot_cell, map.target_cell)) return map;
    }
}

/// Cell where the corridor map's robot starts.
inline constexpr Cell corridor_start{3, 6};

/// A corridor map: walls at x = +-0.75 leave columns 2..4 open; the robot starts in (3, 6) with
/// a random yaw, the target goes to (3, 6 - k), k uniform in [target_min, target_max] (at most
/// 6). Going up from the robot, each row strictly between them gets two pieces in two of the
/// three columns while pieces remain (at most `obstacles`, two per row; rows nearest the robot
/// first); the free column is uniform, except that after an outer column the next row's free
/// column may not be the other outer one, so free cells of consecutive rows touch at least
/// diagonally.
inline Map corridor_map(const Difficulty& difficulty, Rng& rng) {
    Map map;
    map.kind = MapKind::corridor;
    map.difficulty = difficulty;
    map.robot_cell = corridor_start;
    map.robot_yaw = detail::random_yaw(rng);
    const int hi = std::min(difficulty.target_max, 6);
    const int lo = std::min(difficulty.target_min, hi);
    const int k = rng.between(lo, hi);
    map.target_cell = {corridor_start.col, corridor_start.row - k};
    const int rows = std::min(k - 1, difficulty.obstacles / 2);
    detail::PieceBag bag;
    int previous_free = -1;
    for (int i = 0; i < rows; ++i) {
        const int row = corridor_start.row - 1 - i;
        int free_col = 0;
        if (previous_free == 2)
            free_col = rng.between(2, 3);
        else if (previous_free == 4)
            free_col = rng.between(3, 4);
        else
            free_col = rng.between(2, 4);
        previous_free = free_col;
        for (int col = 2; col <= 4; ++col) {
            if (col == free_col) continue;
            const int piece = bag.draw(rng);
            map.obstacles.push_back(
                {piece, inventory_kind(piece), {col, row}, detail::random_yaw(rng)});
        }
    }
    return map;
}

/// A map of the given difficulty (random or corridor).
inline Map make_map(const Difficulty& difficulty, Rng& rng) {
    return difficulty.kind == MapKind::random ? random_map(difficulty, rng)
                                              : corridor_map(difficulty, rng);
}

/// One stage of the authors' training curriculum.
struct CurriculumStage {
    Difficulty difficulty;  ///< maps drawn during the stage
    long long steps = 0;    ///< environment steps spent in the stage
};

/// The authors' training curriculum (3 407 872 steps in all).
inline constexpr std::array<CurriculumStage, 6> training_curriculum = {{
    {{MapKind::random, 10, 10, 10}, 262'144},
    {{MapKind::corridor, 2, 2, 2}, 524'288},
    {{MapKind::corridor, 4, 3, 3}, 524'288},
    {{MapKind::corridor, 6, 4, 4}, 524'288},
    {{MapKind::corridor, 10, 5, 6}, 524'288},
    {{MapKind::random, 25, 10, 12}, 1'048'576},
}};

/// Total steps of the training curriculum.
inline constexpr long long training_curriculum_steps = 3'407'872;

/// One set of evaluation maps.
struct EvaluationSet {
    Difficulty difficulty;  ///< maps of the set
    int episodes = 0;       ///< maps (episodes) in the set
};

/// The six evaluation sets (600 maps).
inline constexpr std::array<EvaluationSet, 6> evaluation_sets = {{
    {{MapKind::corridor, 0, 1, 3}, 100},
    {{MapKind::corridor, 2, 2, 2}, 100},
    {{MapKind::corridor, 4, 3, 3}, 100},
    {{MapKind::corridor, 6, 4, 4}, 100},
    {{MapKind::corridor, 8, 5, 5}, 100},
    {{MapKind::random, 25, 5, 12}, 100},
}};

/// The 600 evaluation maps drawn in order (set 0's 100 maps first) from one generator seeded
/// with `seed`: the same list for every agent evaluated with the same seed.
inline std::vector<Map> evaluation_maps(std::uint64_t seed) {
    Rng rng(seed);
    std::vector<Map> maps;
    for (const EvaluationSet& set : evaluation_sets)
        for (int e = 0; e < set.episodes; ++e) maps.push_back(make_map(set.difficulty, rng));
    return maps;
}

}  // namespace maskrl::envs::nav
