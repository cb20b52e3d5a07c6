#pragma once
/// \file
/// Exploration targets from an occupancy map (frontier exploration, Yamauchi 1997): the
/// frontier is the set of known-free cells next to unknown ones, i.e. the edge of the paper's
/// "black patches". A target is the middle of the nearest frontier cluster the robot can reach
/// through free cells kept clear of obstacles by its reach. `FrontierExplorer` keeps one
/// target and renews it when it is reached, no longer reachable, no longer next to unknown
/// space, or stale (no progress for a while); when nothing reachable is left unknown it says
/// so. `RandomExplorer` is the map-less baseline: uniform targets anywhere in the arena.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include <maskrl/random.hpp>

#include "search/occupancy.hpp"

namespace nav_example {

using namespace maskrl::envs::nav;
using maskrl::Mask;
using maskrl::Rng;

/// How exploration targets are chosen and renewed.
struct ExplorationConfig {
    double inflation = 0.1;             ///< cells within this of an obstacle cell are not
                                        ///< traversable (m): about the robot's reach, 0.0885
    int min_cluster_cells = 4;          ///< smaller frontier clusters are sonar specks, skipped
    double min_target_distance = 0.25;  ///< frontier targets nearer the robot are skipped (m)
    double reach_distance = 0.1;        ///< a target is reached within this (m), as in training
    long long stale_steps = 2'048;      ///< steps without progress that abandon a target
    double progress = 0.05;             ///< a new closest approach by this much is progress (m)
    long long check_steps = 64;         ///< how often the current target is checked on the map
    double unknown_radius = 0.1;        ///< a frontier target is used up once no unknown cell
                                        ///< lies within this of it (m)
    double abandoned_radius = 0.4;      ///< frontier cells near an abandoned target are skipped
    double target_clearance = 0.15;     ///< a target cell has no obstacle cell within this (m)
    double escape_radius = 0.15;        ///< free cells this near the robot are traversable even
                                        ///< inside the inflation, so a robot hugging an obstacle
                                        ///< can still plan its way out (m)
};

/// What a breadth-first search over the map found, from the robot's cell.
struct Reachability {
    std::vector<std::uint8_t> traversable;  ///< per cell: known free, clear of obstacles
    std::vector<int> steps;                 ///< per cell: 8-connected BFS steps; -1 unreachable
};

/// Traversable cells: free, and no obstacle cell whose centre lies within `inflation` of theirs.
inline std::vector<std::uint8_t> traversable_cells(const OccupancyGrid& grid, double inflation) {
    const int n = grid.size();
    std::vector<std::uint8_t> ok(static_cast<std::size_t>(grid.cell_count()), 0);
    for (int i = 0; i < grid.cell_count(); ++i)
        ok[static_cast<std::size_t>(i)] = grid.state(i) == CellState::free;
    const int reach = static_cast<int>(std::floor(inflation / grid.cell_size()));
    const double r2 = (inflation / grid.cell_size()) * (inflation / grid.cell_size());
    for (int i = 0; i < grid.cell_count(); ++i) {
        if (grid.state(i) != CellState::obstacle) continue;
        const GridCell c = grid.cell(i);
        for (int dr = -reach; dr <= reach; ++dr)
            for (int dc = -reach; dc <= reach; ++dc) {
                const GridCell o{c.col + dc, c.row + dr};
                if (dc * dc + dr * dr <= r2 && o.col >= 0 && o.row >= 0 && o.col < n && o.row < n)
                    ok[static_cast<std::size_t>(grid.index(o))] = 0;
            }
    }
    return ok;
}

/// Which traversable cells the robot at `robot` can reach (8-connected BFS). Free cells within
/// `escape_radius` of the robot count as traversable even inside the inflation, and the robot's
/// own cell is always a start, so that a robot beside an obstacle can drive away.
inline Reachability reachability(const OccupancyGrid& grid, Vec2 robot, double inflation,
                                 double escape_radius = 0.0) {
    Reachability r;
    r.traversable = traversable_cells(grid, inflation);
    for (int i = 0; i < grid.cell_count(); ++i)
        if (grid.state(i) == CellState::free &&
            length_squared(grid.center(grid.cell(i)) - robot) <= escape_radius * escape_radius)
            r.traversable[static_cast<std::size_t>(i)] = 1;
    r.steps.assign(static_cast<std::size_t>(grid.cell_count()), -1);
    std::vector<int> queue;
    queue.reserve(static_cast<std::size_t>(grid.cell_count()));
    const int start = grid.index(grid.cell_of(robot));
    r.steps[static_cast<std::size_t>(start)] = 0;
    queue.push_back(start);
    for (std::size_t head = 0; head < queue.size(); ++head) {
        const int at = queue[head];
        const GridCell c = grid.cell(at);
        for (int dr = -1; dr <= 1; ++dr)
            for (int dc = -1; dc <= 1; ++dc) {
                const GridCell o{c.col + dc, c.row + dr};
                if ((dc == 0 && dr == 0) || !grid.contains(o)) continue;
                const auto next = static_cast<std::size_t>(grid.index(o));
                if (r.steps[next] >= 0 || !r.traversable[next]) continue;
                r.steps[next] = r.steps[static_cast<std::size_t>(at)] + 1;
                queue.push_back(static_cast<int>(next));
            }
    }
    return r;
}

/// Whether a cell has an unknown 4-neighbour.
inline bool next_to_unknown(const OccupancyGrid& grid, GridCell c) {
    constexpr int dc[4] = {1, -1, 0, 0}, dr[4] = {0, 0, 1, -1};
    for (int k = 0; k < 4; ++k) {
        const GridCell o{c.col + dc[k], c.row + dr[k]};
        if (grid.contains(o) && grid.state(o) == CellState::unknown) return true;
    }
    return false;
}

/// Whether some cell in `state` has its centre within `radius` of `p`.
inline bool any_cell_within(const OccupancyGrid& grid, Vec2 p, double radius, CellState state) {
    const GridCell lo = grid.cell_of({p.x - radius, p.y + radius});
    const GridCell hi = grid.cell_of({p.x + radius, p.y - radius});
    for (int row = lo.row; row <= hi.row; ++row)
        for (int col = lo.col; col <= hi.col; ++col)
            if (grid.state(GridCell{col, row}) == state &&
                length_squared(grid.center({col, row}) - p) <= radius * radius)
                return true;
    return false;
}

/// Whether some unknown cell's centre lies within `radius` of `p`.
inline bool unknown_near(const OccupancyGrid& grid, Vec2 p, double radius) {
    return any_cell_within(grid, p, radius, CellState::unknown);
}

/// A frontier cluster: 8-connected reachable frontier cells.
struct FrontierCluster {
    std::vector<int> cells;  ///< flat indices
    Vec2 target;             ///< the cluster's cell nearest its centroid (so a cell of it)
    int steps = 0;           ///< BFS steps from the robot to `target`
};

/// Whether no obstacle cell's centre lies within `radius` of `p`.
inline bool clear_of_obstacles(const OccupancyGrid& grid, Vec2 p, double radius) {
    return !any_cell_within(grid, p, radius, CellState::obstacle);
}

/// The reachable frontier cells of `grid` for a robot at `robot`, less those within
/// `abandoned_radius` of a `skip` point, grouped into 8-connected clusters. A cluster's target
/// is its cell nearest the centroid among those clear of obstacles by `target_clearance` and at
/// least `min_target_distance` from the robot; clusters with no such cell are left out.
inline std::vector<FrontierCluster> frontier_clusters(const OccupancyGrid& grid,
                                                      const Reachability& reach, Vec2 robot,
                                                      const ExplorationConfig& config,
                                                      std::span<const Vec2> skip = {}) {
    const double skip_radius = config.abandoned_radius;
    const auto n = static_cast<std::size_t>(grid.cell_count());
    std::vector<std::uint8_t> frontier(n, 0), seen(n, 0);
    for (std::size_t i = 0; i < n; ++i) {
        const GridCell c = grid.cell(static_cast<int>(i));
        frontier[i] = reach.steps[i] >= 0 && next_to_unknown(grid, c) &&
                      std::none_of(skip.begin(), skip.end(), [&](Vec2 p) {
                          return length_squared(grid.center(c) - p) <= skip_radius * skip_radius;
                      });
    }
    std::vector<FrontierCluster> clusters;
    std::vector<int> stack;
    for (std::size_t i = 0; i < n; ++i) {
        if (!frontier[i] || seen[i]) continue;
        FrontierCluster cluster;
        stack.assign(1, static_cast<int>(i));
        seen[i] = 1;
        while (!stack.empty()) {
            const int at = stack.back();
            stack.pop_back();
            cluster.cells.push_back(at);
            const GridCell c = grid.cell(at);
            for (int dr = -1; dr <= 1; ++dr)
                for (int dc = -1; dc <= 1; ++dc) {
                    const GridCell o{c.col + dc, c.row + dr};
                    if (!grid.contains(o)) continue;
                    const auto k = static_cast<std::size_t>(grid.index(o));
                    if (frontier[k] && !seen[k]) {
                        seen[k] = 1;
                        stack.push_back(static_cast<int>(k));
                    }
                }
        }
        Vec2 centroid;
        for (int k : cluster.cells) centroid = centroid + grid.center(grid.cell(k));
        centroid = (1.0 / static_cast<double>(cluster.cells.size())) * centroid;
        int best = -1;
        for (int k : cluster.cells) {
            const Vec2 p = grid.center(grid.cell(k));
            if ((best < 0 || length_squared(p - centroid) <
                                 length_squared(grid.center(grid.cell(best)) - centroid)) &&
                length(p - robot) >= config.min_target_distance &&
                clear_of_obstacles(grid, p, config.target_clearance))
                best = k;
        }
        if (best < 0) continue;
        cluster.target = grid.center(grid.cell(best));
        cluster.steps = reach.steps[static_cast<std::size_t>(best)];
        clusters.push_back(std::move(cluster));
    }
    return clusters;
}

/// The exploration target for a robot at `robot`: the target of the reachable frontier
/// cluster of at least `min_cluster_cells` cells with the shortest BFS path, skipping targets
/// nearer than `min_target_distance` and the frontier cells within `abandoned_radius` of an
/// `abandoned` point. None when no such cluster exists (all reachable space is explored).
inline std::optional<Vec2> choose_frontier_target(const OccupancyGrid& grid, Vec2 robot,
                                                  const ExplorationConfig& config,
                                                  std::span<const Vec2> abandoned = {}) {
    const Reachability reach = reachability(grid, robot, config.inflation, config.escape_radius);
    std::optional<Vec2> best;
    int best_steps = 0;
    for (const FrontierCluster& c : frontier_clusters(grid, reach, robot, config, abandoned)) {
        if (static_cast<int>(c.cells.size()) < config.min_cluster_cells) continue;
        if (!best || c.steps < best_steps) {
            best = c.target;
            best_steps = c.steps;
        }
    }
    return best;
}

/// A uniformly random reachable traversable cell at least `min_distance` from the robot (for
/// looking around once nothing is left to explore); none if there is no such cell.
inline std::optional<Vec2> choose_patrol_target(const OccupancyGrid& grid, Vec2 robot,
                                                const ExplorationConfig& config,
                                                double min_distance, Rng& rng) {
    const Reachability reach = reachability(grid, robot, config.inflation, config.escape_radius);
    std::vector<int> cells;
    for (int i = 0; i < grid.cell_count(); ++i)
        if (reach.steps[static_cast<std::size_t>(i)] > 0 &&
            length(grid.center(grid.cell(i)) - robot) >= min_distance)
            cells.push_back(i);
    if (cells.empty()) return std::nullopt;
    return grid.center(grid.cell(cells[rng.below(cells.size())]));
}

/// A uniformly random point of the arena at least 0.1 m from the walls (x drawn first).
inline Vec2 random_arena_point(Rng& rng) {
    const double h = arena_half - 0.1;
    const double x = rng.uniform(-h, h);
    return {x, rng.uniform(-h, h)};
}

/// Why the explorer gave a new target.
enum class TargetReason : std::uint8_t {
    first,        ///< the first target of the search
    reached,      ///< the previous one was reached
    explored,     ///< no unknown space was left next to the previous one
    unreachable,  ///< the map no longer links the robot and the previous one
    stale,        ///< no progress towards the previous one for `stale_steps`
    better,       ///< a frontier appeared while the explorer was only looking around
};

/// Name of a reason ("first", "reached", ...).
constexpr std::string_view to_string(TargetReason reason) {
    constexpr std::array<std::string_view, 6> names = {"first",       "reached", "explored",
                                                       "unreachable", "stale",   "better"};
    return names[static_cast<std::size_t>(reason)];
}

/// An exploration target and where it came from.
struct ExplorationTarget {
    Vec2 position;                              ///< where to go (m)
    TargetReason reason = TargetReason::first;  ///< why it replaced the previous one
    bool frontier = true;  ///< on the frontier (false: looking around, or a random target)
};

/// Keeps the current exploration target of one search and renews it by the rules of
/// `ExplorationConfig`. Call `update` every step; it returns a target when it changed.
class FrontierExplorer {
  public:
    /// An explorer with no target yet; `seed` drives the looking-around targets.
    explicit FrontierExplorer(ExplorationConfig config = {}, std::uint64_t seed = 0)
        : config_(config), rng_(seed) {}

    /// The current target, if any.
    const std::optional<ExplorationTarget>& target() const { return target_; }
    /// Whether the last choice found no frontier: every reachable cell is explored.
    bool exhausted() const { return exhausted_; }
    /// Points abandoned as stale (their frontier is skipped).
    const std::vector<Vec2>& abandoned() const { return abandoned_; }

    /// Checks the current target against the robot at `robot` and the map after step `step`;
    /// returns the new target when it chose one.
    std::optional<ExplorationTarget> update(const OccupancyGrid& grid, Vec2 robot, long long step) {
        if (!target_) return choose(grid, robot, step, TargetReason::first);
        const double d = length(target_->position - robot);
        if (d < best_distance_ - config_.progress) {
            best_distance_ = d;
            progress_step_ = step;
        }
        if (d < config_.reach_distance) return choose(grid, robot, step, TargetReason::reached);
        if (step - progress_step_ >= config_.stale_steps) {
            if (target_->frontier) abandoned_.push_back(target_->position);
            return choose(grid, robot, step, TargetReason::stale);
        }
        if (step - checked_step_ < config_.check_steps) return std::nullopt;
        checked_step_ = step;
        if (!target_->frontier) {
            // Only looking around: switch as soon as the map offers a frontier again.
            if (auto f = choose_frontier_target(grid, robot, config_, abandoned_))
                return set({*f, TargetReason::better, true}, robot, step);
            return std::nullopt;
        }
        if (!unknown_near(grid, target_->position, config_.unknown_radius))
            return choose(grid, robot, step, TargetReason::explored);
        const Reachability reach =
            reachability(grid, robot, config_.inflation, config_.escape_radius);
        if (reach.steps[static_cast<std::size_t>(grid.index(grid.cell_of(target_->position)))] < 0)
            return choose(grid, robot, step, TargetReason::unreachable);
        return std::nullopt;
    }

    /// Forgets the current target (e.g. while the robot drives to something else); the next
    /// `update` chooses afresh.
    void clear() { target_.reset(); }

  private:
    std::optional<ExplorationTarget> choose(const OccupancyGrid& grid, Vec2 robot, long long step,
                                            TargetReason reason) {
        std::optional<Vec2> f = choose_frontier_target(grid, robot, config_, abandoned_);
        if (!f && !abandoned_.empty()) {
            // Nothing else left: the abandoned places may be reachable from here.
            abandoned_.clear();
            f = choose_frontier_target(grid, robot, config_);
        }
        exhausted_ = !f;
        if (f) return set({*f, reason, true}, robot, step);
        std::optional<Vec2> p =
            choose_patrol_target(grid, robot, config_, 2 * config_.min_target_distance, rng_);
        if (!p) p = random_arena_point(rng_);
        return set({*p, reason, false}, robot, step);
    }

    std::optional<ExplorationTarget> set(ExplorationTarget t, Vec2 robot, long long step) {
        target_ = t;
        best_distance_ = length(t.position - robot);
        progress_step_ = step;
        checked_step_ = step;
        return t;
    }

    ExplorationConfig config_;
    Rng rng_;
    std::optional<ExplorationTarget> target_;
    std::vector<Vec2> abandoned_;
    double best_distance_ = 0.0;
    long long progress_step_ = 0, checked_step_ = 0;
    bool exhausted_ = false;
};

/// The map-less baseline: targets uniform over the arena (at least 0.1 m from the walls; to a
/// robot without a map all of it is unknown), renewed only when reached or stale.
class RandomExplorer {
  public:
    /// An explorer with no target yet; `seed` drives the targets.
    explicit RandomExplorer(ExplorationConfig config = {}, std::uint64_t seed = 0)
        : config_(config), rng_(seed) {}

    /// The current target, if any.
    const std::optional<ExplorationTarget>& target() const { return target_; }

    /// As FrontierExplorer::update, without looking at the map.
    std::optional<ExplorationTarget> update(const OccupancyGrid&, Vec2 robot, long long step) {
        TargetReason reason = TargetReason::first;
        if (target_) {
            const double d = length(target_->position - robot);
            if (d < best_distance_ - config_.progress) {
                best_distance_ = d;
                progress_step_ = step;
            }
            if (d < config_.reach_distance)
                reason = TargetReason::reached;
            else if (step - progress_step_ >= config_.stale_steps)
                reason = TargetReason::stale;
            else
                return std::nullopt;
        }
        target_ = ExplorationTarget{random_arena_point(rng_), reason, false};
        best_distance_ = length(target_->position - robot);
        progress_step_ = step;
        return target_;
    }

    /// Forgets the current target; the next `update` draws a new one.
    void clear() { target_.reset(); }

  private:
    ExplorationConfig config_;
    Rng rng_;
    std::optional<ExplorationTarget> target_;
    double best_distance_ = 0.0;
    long long progress_step_ = 0;
};

}  // namespace nav_example
