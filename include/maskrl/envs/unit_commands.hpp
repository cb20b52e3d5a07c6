#pragma once
/// \file
/// A small factored task where the mask of one choice depends on another: choose one of four
/// units, then one of six commands, where each unit has its own legal commands this turn (each
/// command legal with probability 1/2, at least one). The observation shows the goal (a unit
/// and one of its legal commands) and every unit's legal commands; the goal order earns +1,
/// any other legal order 0 and an illegal one -1. Episodes are cut at 32 steps.
///
/// Its action space is MultiDiscrete([4, 6]). How it is masked is a template parameter, so
/// the three variants can be trained side by side:
///  - `conditional`: the command mask follows the unit chosen (the exact legal set);
///  - `product`: a flat MultiDiscrete mask, as sb3-contrib can express it: any unit, and any
///    command legal for at least one unit (illegal orders stay possible);
///  - `none`: no mask.

#include <array>
#include <cstdint>
#include <span>

#include "maskrl/action_space.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/random.hpp"

namespace maskrl::envs {

/// How UnitCommands is masked.
enum class UnitMasking : std::uint8_t { conditional, product, none };

template <UnitMasking Masking>
class UnitCommands {
public:
    static constexpr int units = 4, commands = 6, step_limit = 32;
    /// The `none` variant declares its (constrained-away) masks absent, since any member
    /// named action_mask is otherwise read as a mask declared wrong.
    static constexpr bool has_action_mask = Masking != UnitMasking::none;

    int observation_size() const { return units + commands + units * commands; }
    ActionSpace action_space() const { return ActionSpace::multi_discrete({units, commands}); }

    void reset(std::uint64_t seed, std::span<float> obs) {
        rng_.seed(seed);
        steps_ = 0;
        illegal_ = 0;
        new_turn(obs);
    }

    StepResult step(std::span<const int> order, std::span<float> obs) {
        const int unit = order[0], command = order[1];
        float reward = 0.0f;
        if (!legal_[unit][command]) {
            reward = -1.0f;
            ++illegal_;
        } else if (unit == goal_unit_ && command == goal_command_) {
            reward = 1.0f;
        }
        ++steps_;
        new_turn(obs);
        return {.reward = reward, .truncated = steps_ >= step_limit};
    }

    /// Conditional: every unit for component 0; the chosen unit's legal commands for 1.
    void action_mask(std::span<const int> chosen, int component, std::span<bool> mask) const
        requires(Masking == UnitMasking::conditional)
    {
        if (component == 1)
            for (int c = 0; c < commands; ++c) mask[c] = legal_[chosen[0]][c];
    }

    /// Product: every unit, and the commands legal for at least one unit.
    void action_mask(std::span<bool> mask) const
        requires(Masking == UnitMasking::product)
    {
        for (int c = 0; c < commands; ++c) {
            bool any = false;
            for (int u = 0; u < units; ++u) any |= legal_[u][c];
            mask[units + c] = any;
        }
    }

    /// Illegal orders given in the current episode.
    int illegal_orders() const { return illegal_; }

private:
    void new_turn(std::span<float> obs) {
        for (auto& row : legal_) {
            int count = 0;
            for (bool& l : row) count += (l = rng_.below(2) == 1);
            if (count == 0) row[rng_.below(commands)] = true;
        }
        goal_unit_ = static_cast<int>(rng_.below(units));
        int legal_count = 0;
        for (bool l : legal_[goal_unit_]) legal_count += l;
        int pick = static_cast<int>(rng_.below(static_cast<std::uint64_t>(legal_count)));
        for (int c = 0; c < commands; ++c)
            if (legal_[goal_unit_][c] && pick-- == 0) goal_command_ = c;
        for (auto& v : obs) v = 0.0f;
        obs[goal_unit_] = 1.0f;
        obs[units + goal_command_] = 1.0f;
        for (int u = 0; u < units; ++u)
            for (int c = 0; c < commands; ++c)
                obs[units + commands + u * commands + c] = legal_[u][c] ? 1.0f : 0.0f;
    }

    Rng rng_;
    std::array<std::array<bool, commands>, units> legal_{};
    int goal_unit_ = 0, goal_command_ = 0, steps_ = 0, illegal_ = 0;
};

static_assert(ConditionalMaskedEnvironment<UnitCommands<UnitMasking::conditional>>);
static_assert(FlatMaskedEnvironment<UnitCommands<UnitMasking::product>>);
static_assert(DynamicEnvironment<UnitCommands<UnitMasking::none>>);

}  // namespace maskrl::envs
