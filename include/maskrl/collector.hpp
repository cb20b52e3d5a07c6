#pragma once
/// \file
/// The collection both trainers run: n_steps steps of every environment copy into a
/// RolloutBuffer. What differs between an MLP policy and a recurrent one (what the networks
/// see, how the actions are drawn, how a truncated episode's final observation is valued, what
/// an episode's end resets) comes in as hooks; the order of a step, where each value goes in
/// the buffer and the errors' wording are written here once.

#include <algorithm>
#include <cstddef>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/ppo_trainer_base.hpp"
#include "maskrl/rollout_buffer.hpp"
#include "maskrl/vec_env.hpp"

namespace maskrl::detail {

/// A trainer's part in each step of a collection (built by step_hooks, in this order):
/// - `observe(t)`: the networks' input for step t, observation_size x n_envs (a Ref that
///   stays valid through the step); it is what the buffer stores;
/// - `act(obs, t, actions)`: draws every copy's choices into `actions` (copy e's at
///   e * components) and writes what the policy keeps of the step (log-probabilities; a
///   recurrent critic's values) into the buffer;
/// - `bootstrap(e)`: the value of copy e's final observation, after a truncation;
/// - `stepped(e, end)`: called once copy e's step has ended as `end`.
template <class Observe, class Act, class Bootstrap, class Stepped>
struct StepHooks {
    Observe observe;
    Act act;
    Bootstrap bootstrap;
    Stepped stepped;
};

/// A StepHooks from its four parts, in the order of its members. (A function rather than
/// deduction from designated initialisers, which clang before 17 cannot do for aggregates.)
template <class Observe, class Act, class Bootstrap, class Stepped>
StepHooks<Observe, Act, Bootstrap, Stepped> step_hooks(Observe observe, Act act,
                                                       Bootstrap bootstrap, Stepped stepped) {
    return {std::move(observe), std::move(act), std::move(bootstrap), std::move(stepped)};
}

/// Runs config.n_steps steps of every copy of `envs` into `buffer` (each at its slot): the
/// observation, then the action drawn under the mask, the mask as the draw left it
/// (conditional masks change with the choices), the training reward (detail::training_reward),
/// how the step ended, and at a truncation the final observation's value. `actions` holds a
/// step's choices (n_envs x components). `total_steps` advances by `steps_per_step` per step
/// (all ranks' copies). A non-finite value from an environment is reported as a NonFiniteError
/// that names `update_name` ("PPO update 3 (collection): ...").
template <Environment E, class Hooks>
void collect_steps(VecEnv<E>& envs, RolloutBuffer& buffer, Hooks& hooks, const PpoConfig& config,
                   std::vector<int>& actions, long long& total_steps, long long steps_per_step,
                   const std::string& update_name) {
    const int n_envs = envs.size();
    const int per_block = buffer.copies_per_block();
    const auto k = static_cast<std::ptrdiff_t>(envs.action_space().components());
    for (int t = 0; t < config.n_steps; ++t) {
        const Eigen::Ref<const Matrix> obs = hooks.observe(t);
        for (int l = 0; l < buffer.blocks; ++l)
            buffer.observations.middleCols(buffer.slot(t, l * per_block), per_block) =
                obs.middleCols(l * per_block, per_block);
        hooks.act(obs, t, actions);
        for (int l = 0; l < buffer.blocks; ++l)
            buffer.masks.middleCols(buffer.slot(t, l * per_block), per_block) =
                envs.masks().middleCols(l * per_block, per_block);
        for (int e = 0; e < n_envs; ++e)
            std::copy_n(actions.begin() + e * k, k, buffer.actions.begin() + buffer.slot(t, e) * k);
        try {
            envs.step(actions);
        } catch (const NonFiniteError& err) {
            throw NonFiniteError(update_name + " (collection): " + err.what());
        }
        for (int e = 0; e < n_envs; ++e) {
            const auto i = static_cast<std::size_t>(buffer.slot(t, e));
            buffer.rewards[i] = training_reward(envs, e, config);
            buffer.ends[i] = step_end(envs, e);
            if (buffer.ends[i] == StepEnd::truncated)
                buffer.bootstrap_values[i] = hooks.bootstrap(e);
            hooks.stepped(e, buffer.ends[i]);
        }
        total_steps += steps_per_step;
    }
}

}  // namespace maskrl::detail
