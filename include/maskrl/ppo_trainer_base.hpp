#pragma once
/// \file
/// What the two trainers, Ppo (MLP policies) and RecurrentPpo (GRU policies), share besides the
/// update (ppo_update.hpp): the settings, the environment copies, the generator, the step and
/// update counters with their accessors, and the collection's helpers.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <utility>
#include <vector>

#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/gae.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/ppo_update.hpp"
#include "maskrl/random.hpp"
#include "maskrl/vec_env.hpp"

namespace maskrl {

namespace detail {

/// The learning rate of `config`'s schedule after `total_steps` steps.
inline float scheduled_learning_rate(const PpoConfig& config, long long total_steps) {
    if (config.lr_schedule == LrSchedule::constant) return config.learning_rate;
    const double remaining =
        1.0 - static_cast<double>(total_steps) / static_cast<double>(config.lr_horizon);
    return static_cast<float>(config.learning_rate * std::max(0.0, remaining));
}

/// 1 - Var(returns - values) / Var(returns) over this process's rollout and, through
/// `share(sums, count)` (which adds the other ranks' parts into `sums`), over `ranks` ranks'
/// rollouts of the same size; NaN when the returns do not vary.
template <class Share>
float explained_variance(std::span<const float> returns, std::span<const float> values, int ranks,
                         Share&& share) {
    const std::size_t n = returns.size();
    double sums[2] = {0, 0};
    for (std::size_t i = 0; i < n; ++i) {
        sums[0] += returns[i];
        sums[1] += returns[i] - values[i];
    }
    share(sums, 2);
    const double all = static_cast<double>(n) * ranks;
    const double mean_r = sums[0] / all, mean_d = sums[1] / all;
    double vars[2] = {0, 0};
    for (std::size_t i = 0; i < n; ++i) {
        vars[0] += (returns[i] - mean_r) * (returns[i] - mean_r);
        const double d = returns[i] - values[i] - mean_d;
        vars[1] += d * d;
    }
    share(vars, 2);
    if (vars[0] == 0) return std::numeric_limits<float>::quiet_NaN();
    return static_cast<float>(1.0 - vars[1] / vars[0]);
}

/// How copy `e` of `envs` ended its last step.
template <class Envs>
StepEnd step_end(const Envs& envs, int e) {
    return envs.terminated(e)  ? StepEnd::terminated
           : envs.truncated(e) ? StepEnd::truncated
                               : StepEnd::none;
}

/// The reward PPO learns from for copy `e`'s last step: the environment's reward, plus
/// invalid_action_penalty per invalid action the step reported, times reward_scale.
template <class Envs>
float training_reward(const Envs& envs, int e, const PpoConfig& config) {
    float reward = envs.rewards()(e);
    // only when set: adding 0 would turn a reward of -0 into +0, and the bits must stay
    if (config.invalid_action_penalty != 0.0f)
        reward += config.invalid_action_penalty * static_cast<float>(envs.invalid_actions(e));
    return reward * config.reward_scale;
}

/// Runs one iteration's two phases into a fresh IterationStats with their wall times.
template <class Collect, class Update>
IterationStats timed_iteration(Collect&& collect, Update&& update) {
    IterationStats stats;
    const auto t0 = std::chrono::steady_clock::now();
    collect();
    const auto t1 = std::chrono::steady_clock::now();
    update(stats);
    const auto t2 = std::chrono::steady_clock::now();
    stats.collect_seconds = std::chrono::duration<double>(t1 - t0).count();
    stats.update_seconds = std::chrono::duration<double>(t2 - t1).count();
    return stats;
}

/// Runs a collection; when it throws, puts `total_steps` back, marks the copies for a reset
/// before the next collection, drops the episodes they finished, and rethrows.
template <class Envs, class Collect>
void collect_or_discard(long long& total_steps, bool& need_reset, Envs& envs, Collect&& collect) {
    const long long before = total_steps;
    try {
        collect();
    } catch (...) {
        total_steps = before;
        need_reset = true;
        (void)envs.take_finished_episodes();
        throw;
    }
}

/// Draws the actions of copies first .. first + m - 1 of `envs` from the actor's `logits` (one
/// column each) under their masks into `chosen` (each copy's choices at copy * components),
/// with `rng` in copy order; `dist` keeps the distributions. With conditional masks each
/// component is drawn once its mask is known, the mask following the choices before it.
template <Environment E>
void draw_actions(VecEnv<E>& envs, MaskedCategorical& dist, const Matrix& logits, int first, int m,
                  std::vector<int>& chosen, Rng& rng) {
    const auto k = static_cast<std::size_t>(envs.action_space().components());
    const std::span<const int> nvec = envs.action_space().nvec;
    if constexpr (VecEnv<E>::conditional_masks) {
        dist.prepare(logits, envs.masks().middleCols(first, m), nvec);
        for (int c = 0; c < static_cast<int>(k); ++c) {
            for (int e = first; e < first + m; ++e)
                envs.component_mask(e, std::span<const int>(chosen).subspan(e * k, k), c);
            dist.compute_component(logits, envs.masks().middleCols(first, m), c);
            for (int b = 0; b < m; ++b) chosen[(first + b) * k + c] = dist.sample_component(b, c, rng);
        }
    } else {
        dist.compute(logits, envs.masks().middleCols(first, m), nvec);
        for (int b = 0; b < m; ++b)
            dist.sample(b, rng, std::span<int>(chosen).subspan((first + b) * k, k));
    }
}

}  // namespace detail

/// The state and accessors every PPO trainer of environment `E` has.
template <Environment E>
class PpoTrainerBase {
  public:
    /// Observation values per copy.
    int observation_size() const { return envs_.observation_size(); }
    /// The environment's action space.
    const ActionSpace& action_space() const { return envs_.action_space(); }
    /// Steps collected per iteration by this process (all its copies).
    long long rollout_size() const {
        return static_cast<long long>(config_.n_steps) * config_.n_envs;
    }
    /// Learning rate at the current step count (the update uses it after collecting, at the
    /// step count it has then, as sb3 does).
    float current_learning_rate() const {
        return detail::scheduled_learning_rate(config_, total_steps_);
    }

    const PpoConfig& config() const { return config_; }
    /// Changes the linear schedule's horizon (e.g. per curriculum stage); a rejected value
    /// leaves the configuration as it was.
    void set_lr_horizon(long long horizon) {
        PpoConfig c = config_;
        c.lr_horizon = horizon;
        c.validate();
        config_ = std::move(c);
    }
    /// Changes the schedule's starting rate; a rejected value leaves the configuration as it was.
    void set_learning_rate(float lr) {
        PpoConfig c = config_;
        c.learning_rate = lr;
        c.validate();
        config_ = std::move(c);
    }

    /// The environment copies (`envs().env(i)` is copy i).
    VecEnv<E>& envs() { return envs_; }
    /// The trainer's generator (sampling, shuffling; of the first shard), for checkpoints.
    Rng& rng() { return rng_; }
    /// Environment steps so far (all copies, all ranks).
    long long total_steps() const { return total_steps_; }
    /// Updates so far.
    long long iterations() const { return iterations_; }
    /// Restores counters when resuming from a checkpoint.
    void set_progress(long long total_steps, long long iterations) {
        total_steps_ = total_steps;
        iterations_ = iterations;
    }

  protected:
    /// `config` validated (and its memory checked) by the trainer; copy i of n_envs gets the
    /// i-th generator split from Rng(seed), the trainer's own generator is Rng(seed).
    PpoTrainerBase(const E& prototype, PpoConfig config, std::uint64_t seed)
        : config_(std::move(config)),
          envs_(std::vector<E>(config_.n_envs, prototype), Rng(seed).split(),
                config_.env_threads),
          rng_(seed) {}

    int components() const { return action_space().components(); }

    /// Runs `collect` as one collection: when it throws, the rollout in progress is
    /// discarded (detail::collect_or_discard) and `reset` runs before the next collection.
    template <class Reset, class Collect>
    void collect_or_discard(Reset&& reset, Collect&& collect) {
        detail::collect_or_discard(total_steps_, envs_need_reset_, envs_, [&] {
            if (envs_need_reset_) {
                reset();
                envs_need_reset_ = false;
            }
            collect();
        });
    }

    PpoConfig config_;
    VecEnv<E> envs_;
    Rng rng_;
    long long total_steps_ = 0;
    long long iterations_ = 0;
    bool envs_need_reset_ = false;  // a collection threw: reset every copy before the next one
};

}  // namespace maskrl
