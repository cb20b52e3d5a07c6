#pragma once
/// \file
/// Harvest: a microRTS-style resource-gathering task, the one Huang and Ontañón used to compare
/// ways of handling invalid actions (S. Huang, S. Ontañón, "A Closer Look at Invalid Action
/// Masking in Policy Gradient Algorithms", FLAIRS 2022, arXiv 2006.14171; its maps are
/// gym-microrts' MicrortsMining 4x4, 10x10, 16x16 and 24x24). Written here from the rules the
/// study states, not from its code.
///
/// Two players on a square grid without walls. Player 0 (the agent) has a base and a worker;
/// player 1 has the same and never acts. Two resource patches lie in opposite corners. Each
/// step issues one order to one unit and then advances the game by 10 ticks:
///  - a worker moves to, harvests from, or returns to an orthogonally adjacent cell in 10 ticks
///    (so within the step); it carries at most 1 resource and harvests only when empty-handed;
///  - a base produces a worker on an adjacent free cell in 50 ticks (5 steps) for 1 resource,
///    paid when the order is given; the cell is kept free until the worker appears;
///  - a worker attacks an orthogonally adjacent enemy unit for 1 hit point in 5 ticks;
///  - the agent gets +1 for every harvest and +1 for every return; the episode is truncated
///    after 200 steps, or terminated when player 1 has no unit left.
/// Each player starts with 5 resources; a patch holds 20 or 25. With no other worker, 40 is
/// the near patch used up (20 harvests and 20 returns).
///
/// Action: MultiDiscrete([hw, 6, 4, 4, 4, 4, 7, hw]): the source cell (y * width + x); the
/// action type (noop, move, harvest, return, produce, attack); the move, harvest, return and
/// produce directions (up, right, down, left); the type to produce (resource, base, barracks,
/// worker, light, heavy, ranged); the attack's target cell. Only the components the type reads
/// matter.
///
/// Mask (as the study's): the source cell allows exactly our units that are not busy, and the
/// attack target exactly the cells of enemy units; every other component is left open. (The
/// study's later unit masks also restrict the action type and parameters per unit; this task
/// leaves those open, as the comparison ran.) The mask does not depend on earlier choices, so
/// it is a flat mask. If no unit of ours is idle, or no enemy unit is left, that component is
/// left fully open instead (a component must allow something); the order is then invalid or a
/// no-op as below.
///
/// Invalid orders: a source cell without an idle unit of ours is an invalid action, counted in
/// invalid_actions() and reported in StepResult::invalid_actions (so a trainer can penalise
/// it); nothing happens. An order a valid unit cannot carry out (a move into an occupied cell,
/// a harvest with nothing adjacent, a base told to move, a type other than worker to produce)
/// becomes a no-op and is not counted, as in the study. Barracks and combat units are never
/// built (nothing in these maps needs them); their planes stay zero.
///
/// Observation: 27 one-hot planes per cell, written channel-major, 27 x H x W (plane p of cell
/// (x, y) at p * H * W + y * W + x); the study's H x W x 27 holds the same numbers in
/// another order. The planes: hit points 0, 1, 2, 3, >= 4 (5); carried resources 0 .. >= 4, a
/// patch's amount left for a resource (5); owner: none, player 0, player 1 (3); unit type:
/// empty, resource, base, barracks, worker, light, heavy, ranged (8); current action: none,
/// move, harvest, return, produce, attack (6). An empty cell is (0 hit points, 0 carried, no
/// owner, empty, none).
///
/// The task has no randomness: reset's seed is unused, and the same orders give the same
/// states. step() allocates nothing.

#include <algorithm>
#include <array>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/grid_shape.hpp"
#include "maskrl/environment.hpp"

namespace maskrl::envs {

/// What a Harvest cell holds.
enum class HarvestUnitType : std::uint8_t {
    empty = 0, resource, base, barracks, worker, light, heavy, ranged
};
/// The order a unit is carrying out (none when idle); also the action-type component's values
/// (`ret` is the return to base: `return` is a keyword).
enum class HarvestAction : std::uint8_t { none = 0, move, harvest, ret, produce, attack };

/// One cell of the Harvest grid and the unit on it.
struct HarvestCell {
    HarvestUnitType type = HarvestUnitType::empty;  ///< what stands here
    int owner = -1;      ///< 0 the agent, 1 the passive player, -1 none (resources, empty)
    int hit_points = 0;  ///< 0 on an empty cell
    int carried = 0;     ///< a worker's load, or a resource patch's amount left
    HarvestAction action = HarvestAction::none;  ///< the order in progress
    int ticks_left = 0;  ///< until the order completes
    int target = -1;     ///< the order's target cell
    bool reserved = false;  ///< a worker will appear here (a base's production)
};

/// Harvest settings.
struct HarvestOptions {
    int map_size = 4;     ///< 4, 10, 16 or 24 (MicrortsMining4x4 .. 24x24)
    bool masked = true;   ///< whether action_mask() restricts the source cell and attack target
};

/// The microRTS-style harvest task (see the file comment).
class Harvest {
public:
    static constexpr int planes = 27;          ///< one-hot planes per cell
    static constexpr int episode_steps = 200;  ///< the truncation limit
    static constexpr int ticks_per_step = 10;  ///< game time one step advances
    /// How long each order takes, in ticks.
    static constexpr int move_ticks = 10, harvest_ticks = 10, return_ticks = 10;
    static constexpr int produce_ticks = 50, attack_ticks = 5;
    /// A worker's price, and each player's resources at the start.
    static constexpr int worker_cost = 1, starting_stock = 5;
    /// Hit points of a new unit.
    static constexpr int worker_hit_points = 1, base_hit_points = 10;
    /// Components of the action, in order.
    enum Component : int {
        source = 0, action_type, move_direction, harvest_direction, return_direction,
        produce_direction, produce_type, attack_target
    };
    /// Where each group of planes starts.
    static constexpr int hit_point_planes = 0, carried_planes = 5, owner_planes = 10,
                         type_planes = 13, action_planes = 21;

    /// Throws std::invalid_argument unless options.map_size is 4, 10, 16 or 24.
    explicit Harvest(HarvestOptions options = {}) : options_(options) {
        if (!layout_of(options.map_size))
            throw std::invalid_argument("Harvest: map_size = " + std::to_string(options.map_size) +
                                        ", expected 4, 10, 16 or 24");
        size_ = options.map_size;
        cells_.resize(static_cast<std::size_t>(size_ * size_));
    }

    /// Declares the mask even when `masked` is off (the mask is then all open), so one type
    /// serves every regime.
    static constexpr bool has_action_mask = true;

    /// planes x size x size.
    int observation_size() const { return planes * size_ * size_; }
    /// The observation as a grid: {channels, height, width}.
    GridShape observation_shape() const { return {planes, size_, size_}; }
    /// MultiDiscrete([hw, 6, 4, 4, 4, 4, 7, hw]), hw = size * size.
    ActionSpace action_space() const {
        const std::array<int, 8> n = choices();
        return ActionSpace::multi_discrete(std::vector<int>(n.begin(), n.end()));
    }
    /// Cells per side.
    int size() const { return size_; }
    /// The settings it was built with.
    const HarvestOptions& options() const { return options_; }

    /// Lays out the map; the seed is unused (the task is deterministic).
    void reset(std::uint64_t /*seed*/, std::span<float> obs) {
        const Layout& map = *layout_of(size_);
        std::fill(cells_.begin(), cells_.end(), HarvestCell{});
        for (const Patch& p : map.patches)
            cells_[index(p.x, p.y)] = {.type = HarvestUnitType::resource, .hit_points = 1,
                                       .carried = p.amount};
        place(map.base, 0, HarvestUnitType::base);
        place(map.worker, 0, HarvestUnitType::worker);
        place(map.enemy_base, 1, HarvestUnitType::base);
        place(map.enemy_worker, 1, HarvestUnitType::worker);
        stock_ = {starting_stock, starting_stock};
        steps_ = 0;
        invalid_actions_ = 0;
        write_observation(obs);
    }

    /// Issues `action` (one choice per component) and advances the game by one step. An
    /// action of another length, or a component outside its range, throws
    /// std::invalid_argument naming it (an order the game cannot hold, unlike an invalid
    /// order, which is counted).
    StepResult step(std::span<const int> action, std::span<float> obs) {
        check_action(action);
        float reward = 0.0f;
        int invalid = 0;
        const int from = action[source];
        if (idle_own_unit(from))
            issue(from, action);
        else
            invalid = 1;
        invalid_actions_ += invalid;
        reward += advance();
        ++steps_;
        write_observation(obs);
        return {.reward = reward,
                .terminated = !has_units(1),
                .truncated = steps_ >= episode_steps,
                .invalid_actions = invalid};
    }

    /// The study's mask (see the file comment); all open when options().masked is off.
    void action_mask(std::span<bool> mask) const {
        if (!options_.masked) return;
        const int hw = size_ * size_;
        const auto target_at = static_cast<std::size_t>(hw + 6 + 4 * 4 + 7);
        bool any_source = false, any_target = false;
        for (int i = 0; i < hw; ++i) {
            any_source |= mask[static_cast<std::size_t>(i)] = idle_own_unit(i);
            any_target |= mask[target_at + static_cast<std::size_t>(i)] =
                cells_[static_cast<std::size_t>(i)].owner == 1;
        }
        if (!any_source) std::fill_n(mask.begin(), hw, true);
        if (!any_target)
            std::fill_n(mask.begin() + static_cast<std::ptrdiff_t>(target_at), hw, true);
    }

    /// Invalid actions (source cells without an idle unit of ours) in the current episode.
    int invalid_actions() const { return invalid_actions_; }
    /// Steps taken in the current episode.
    int steps() const { return steps_; }
    /// Resources player `player` (0 or 1) holds.
    int stock(int player) const { return stock_[static_cast<std::size_t>(player)]; }
    /// The cell at column x, row y.
    const HarvestCell& cell(int x, int y) const { return cells_[index(x, y)]; }
    /// The cell with index y * size() + x (the source and target components' numbering).
    const HarvestCell& cell(int i) const { return cells_[static_cast<std::size_t>(i)]; }
    /// Whether cell i holds a unit of ours with no order in progress.
    bool idle_own_unit(int i) const {
        const HarvestCell& c = cells_[static_cast<std::size_t>(i)];
        return c.owner == 0 && c.action == HarvestAction::none;
    }

private:
    // Throws std::invalid_argument unless `action` has one choice per component, each in the
    // range action_space() gives it.
    void check_action(std::span<const int> action) const {
        static constexpr std::array<const char*, 8> names = {
            "source", "action type", "move direction", "harvest direction",
            "return direction", "produce direction", "produce type", "attack target"};
        if (action.size() != names.size())
            throw std::invalid_argument("Harvest::step: an action of " +
                                        std::to_string(action.size()) +
                                        " components, expected 8");
        const std::array<int, 8> n = choices();
        for (std::size_t c = 0; c < n.size(); ++c)
            if (action[c] < 0 || action[c] >= n[c])
                throw std::invalid_argument(
                    "Harvest::step: action component " + std::to_string(c) + " (" + names[c] +
                    ") = " + std::to_string(action[c]) + ", expected 0 to " +
                    std::to_string(n[c] - 1));
    }

    // Choices per component: the action space's, without building an ActionSpace (step()
    // checks against them and allocates nothing).
    std::array<int, 8> choices() const {
        const int hw = size_ * size_;
        return {hw, 6, 4, 4, 4, 4, 7, hw};
    }

    struct Point {
        int x, y;
    };
    struct Patch {
        int x, y, amount;
    };
    struct Layout {
        int size;
        std::array<Patch, 2> patches;
        Point base, worker, enemy_base, enemy_worker;
    };
    // The study's maps, (x, y) = (column, row).
    static const Layout* layout_of(int size) {
        static constexpr std::array<Layout, 4> maps = {{
            {4, {{{0, 0, 20}, {3, 3, 20}}}, {2, 1}, {1, 1}, {1, 2}, {2, 2}},
            {10, {{{0, 0, 20}, {9, 9, 20}}}, {2, 1}, {1, 1}, {7, 8}, {8, 8}},
            {16, {{{0, 1, 20}, {15, 14, 25}}}, {2, 2}, {1, 1}, {13, 13}, {14, 14}},
            {24, {{{0, 1, 20}, {23, 22, 25}}}, {2, 2}, {1, 1}, {21, 21}, {22, 22}},
        }};
        for (const Layout& m : maps)
            if (m.size == size) return &m;
        return nullptr;
    }

    std::size_t index(int x, int y) const { return static_cast<std::size_t>(y * size_ + x); }
    HarvestCell& at(int i) { return cells_[static_cast<std::size_t>(i)]; }
    const HarvestCell& at(int i) const { return cells_[static_cast<std::size_t>(i)]; }
    void place(Point p, int owner, HarvestUnitType type) {
        cells_[index(p.x, p.y)] = {
            .type = type, .owner = owner,
            .hit_points = type == HarvestUnitType::base ? base_hit_points : worker_hit_points};
    }

    // The cell next to `from` in direction d (up, right, down, left), or -1 off the grid.
    int neighbour(int from, int d) const {
        static constexpr int dx[] = {0, 1, 0, -1}, dy[] = {-1, 0, 1, 0};
        const int x = from % size_ + dx[d], y = from / size_ + dy[d];
        return x >= 0 && x < size_ && y >= 0 && y < size_ ? y * size_ + x : -1;
    }
    bool free_cell(int i) const {
        return i >= 0 && at(i).type == HarvestUnitType::empty && !at(i).reserved;
    }
    bool has_units(int player) const {
        return std::any_of(cells_.begin(), cells_.end(),
                           [&](const HarvestCell& c) { return c.owner == player; });
    }

    // Starts the order `action` of the idle unit at `from` if the unit can carry it out;
    // otherwise the unit stays idle (a no-op).
    void issue(int from, std::span<const int> action) {
        HarvestCell& unit = at(from);
        const bool worker = unit.type == HarvestUnitType::worker;
        const auto type = static_cast<HarvestAction>(action[action_type]);
        int target = -1, ticks = 0;
        switch (type) {
            case HarvestAction::none:
                return;
            case HarvestAction::move:
                target = neighbour(from, action[move_direction]);
                if (!worker || !free_cell(target)) return;
                ticks = move_ticks;
                break;
            case HarvestAction::harvest:
                target = neighbour(from, action[harvest_direction]);
                if (!worker || unit.carried > 0 || target < 0 ||
                    at(target).type != HarvestUnitType::resource)
                    return;
                ticks = harvest_ticks;
                break;
            case HarvestAction::ret:
                target = neighbour(from, action[return_direction]);
                if (!worker || unit.carried == 0 || target < 0 ||
                    at(target).type != HarvestUnitType::base || at(target).owner != unit.owner)
                    return;
                ticks = return_ticks;
                break;
            case HarvestAction::produce:
                target = neighbour(from, action[produce_direction]);
                if (unit.type != HarvestUnitType::base ||
                    action[produce_type] != static_cast<int>(HarvestUnitType::worker) - 1 ||
                    !free_cell(target) ||
                    stock_[static_cast<std::size_t>(unit.owner)] < worker_cost)
                    return;
                stock_[static_cast<std::size_t>(unit.owner)] -= worker_cost;
                at(target).reserved = true;
                ticks = produce_ticks;
                break;
            case HarvestAction::attack: {
                target = action[attack_target];
                const int dx = target % size_ - from % size_, dy = target / size_ - from / size_;
                if (!worker || at(target).owner < 0 || at(target).owner == unit.owner ||
                    dx * dx + dy * dy > 1)
                    return;
                ticks = attack_ticks;
                break;
            }
        }
        unit.action = type;
        unit.ticks_left = ticks;
        unit.target = target;
    }

    // Advances every order by one step's ticks, completing those that end within it (in cell
    // order, which no outcome depends on: targets are checked and reserved when issued).
    // Returns the reward of the orders completed.
    float advance() {
        float reward = 0.0f;
        const int hw = size_ * size_;
        // the clocks first, then the completions: a unit that moves lands on another cell and
        // must not be advanced twice
        for (int i = 0; i < hw; ++i) {
            HarvestCell& unit = at(i);
            if (unit.action == HarvestAction::none || unit.ticks_left <= 0) continue;
            unit.ticks_left -= ticks_per_step;
        }
        for (int i = 0; i < hw; ++i) {
            HarvestCell& unit = at(i);
            if (unit.action == HarvestAction::none || unit.ticks_left > 0) continue;
            reward += complete(i);
        }
        return reward;
    }

    // Carries out the finished order of the unit at cell i.
    float complete(int i) {
        HarvestCell& unit = at(i);
        const HarvestAction done = unit.action;
        const int target = unit.target;
        unit.action = HarvestAction::none;
        unit.ticks_left = 0;
        unit.target = -1;
        HarvestCell& other = at(target);
        switch (done) {
            case HarvestAction::move:
                other = unit;
                unit = HarvestCell{};
                return 0.0f;
            case HarvestAction::harvest:
                if (other.type != HarvestUnitType::resource) return 0.0f;
                unit.carried += 1;
                if (--other.carried == 0) other = HarvestCell{};
                return unit.owner == 0 ? 1.0f : 0.0f;
            case HarvestAction::ret:
                stock_[static_cast<std::size_t>(unit.owner)] += unit.carried;
                unit.carried = 0;
                return unit.owner == 0 ? 1.0f : 0.0f;
            case HarvestAction::produce:
                other = {.type = HarvestUnitType::worker, .owner = unit.owner,
                         .hit_points = worker_hit_points};
                return 0.0f;
            case HarvestAction::attack:
                if (other.owner >= 0 && --other.hit_points <= 0) other = HarvestCell{};
                return 0.0f;
            case HarvestAction::none:
                break;
        }
        return 0.0f;
    }

    // obs: planes x size x size, one-hot per group (see the file comment).
    void write_observation(std::span<float> obs) const {
        std::fill(obs.begin(), obs.end(), 0.0f);
        const int hw = size_ * size_;
        for (int i = 0; i < hw; ++i) {
            const HarvestCell& c = cells_[static_cast<std::size_t>(i)];
            const auto set = [&](int plane) {
                obs[static_cast<std::size_t>(plane * hw + i)] = 1.0f;
            };
            set(hit_point_planes + std::min(c.hit_points, 4));
            set(carried_planes + std::min(c.carried, 4));
            set(owner_planes + c.owner + 1);
            set(type_planes + static_cast<int>(c.type));
            set(action_planes + static_cast<int>(c.action));
        }
    }

    HarvestOptions options_;
    int size_ = 4;
    std::vector<HarvestCell> cells_;  // size x size, row-major
    std::array<int, 2> stock_{};
    int steps_ = 0, invalid_actions_ = 0;
};

static_assert(FlatMaskedEnvironment<Harvest>);

}  // namespace maskrl::envs
