#pragma once
/// \file
/// Proximal Policy Optimisation with invalid-action masking (Maskable PPO).
///
/// One call to Ppo::iterate() runs one iteration in three phases, written below in the order
/// they run: (1) collect n_steps transitions from every environment copy, sampling from the
/// masked policy and storing each step's mask; (2) compute GAE advantages; (3) update actor and
/// critic for n_epochs over shuffled minibatches, re-applying the stored masks when
/// log-probabilities are recomputed. The settings (PpoConfig) carry their usual names.
///
/// Ppo<E> is the part that depends on the environment: the copies and the collection
/// (collector.hpp). The policy, its optimisers, the rollout buffer and phases 2 and 3 are a
/// PpoLearner (ppo_learner.hpp), the same for every environment.

#include <algorithm>
#include <array>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "maskrl/collector.hpp"
#include "maskrl/data_parallel.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/detail/float_mode.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/observation_normalizer.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo_learner.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/ppo_trainer_base.hpp"
#include "maskrl/ppo_update.hpp"
#include "maskrl/random.hpp"
#include "maskrl/training_memory.hpp"
#include "maskrl/vec_env.hpp"

namespace maskrl {

/// Maskable PPO on copies of environment `E`.
template <Environment E>
class Ppo : public PpoTrainerBase<E> {
    using Base = PpoTrainerBase<E>;
    // the base's members, found without this-> (the base depends on E)
    using Base::components, Base::config_, Base::envs_, Base::iterations_, Base::rng_,
        Base::total_steps_;

public:
    /// Trains on `config.n_envs` copies of `prototype`; `seed` fixes initialisation, episode
    /// seeds, action sampling and minibatch order. With `parallel` (data_parallel.hpp) the
    /// training is shared among shards and ranks: every rank starts from the same parameters,
    /// rank r's copies get the episode seeds of copies r * n_envs and up of one run, and each
    /// shard samples and shuffles with a generator of its own. config.n_envs is per rank (split
    /// evenly among its shards) and config.batch_size per shard: a minibatch is the union of
    /// every shard's batch_size samples, its gradient the mean of the shards' gradients.
    Ppo(const E& prototype, PpoConfig config, std::uint64_t seed, DataParallel parallel = {});

    /// Runs one iteration (collect, advantages, update) and returns its statistics.
    IterationStats iterate();

    /// Phase 1 alone: fills the rollout buffer with n_steps transitions from every copy.
    /// (iterate() runs all phases; the split serves benchmarks and custom loops.)
    void collect_rollout();
    /// Phases 2 and 3 alone on the current rollout buffer: advantages, then the update.
    void update_policy(IterationStats& stats) {
        learner_.update(this->current_learning_rate(), rng_, update_name(), stats);
    }

    // ---- Settings and state (and PpoTrainerBase's) ------------------------------------------

    using Base::action_space, Base::observation_size, Base::rollout_size;
    /// Steps collected per iteration by all ranks together (what total_steps() advances by).
    long long steps_per_iteration() const {
        return rollout_size() * learner_.data_parallel().ranks();
    }
    /// How this trainer takes part in data-parallel training.
    const DataParallel& data_parallel() const { return learner_.data_parallel(); }

    /// The policy being trained (a reference: copy it to keep a snapshot).
    ActorCritic& policy() { return learner_.policy(); }
    const ActorCritic& policy() const { return learner_.policy(); }
    AdamState& actor_optimizer() { return learner_.optimizers()[0]; }
    AdamState& critic_optimizer() { return learner_.optimizers()[1]; }
    /// Adam's states, one per parameter block, named by optimizer_names (a checkpoint stores
    /// part p as section "adam." + optimizer_names[p]).
    std::span<AdamState> optimizers() { return learner_.optimizers(); }
    static constexpr std::array<std::string_view, 2> optimizer_names = {"actor", "critic"};
    /// Replaces the policy's parameters by `loaded`'s, keeping the trainer's precision; throws
    /// std::invalid_argument unless its networks have the trainer's shapes and it acts in the
    /// trainer's action space.
    void set_parameters(const ActorCritic& loaded) { learner_.set_parameters(loaded); }
    /// The running observation statistics (size 0 unless config().normalize_observations).
    const ObservationNormalizer& observation_normalizer() const {
        return learner_.observation_normalizer();
    }
    /// Replaces them (a checkpoint's); throws std::invalid_argument on another size.
    void set_observation_normalizer(ObservationNormalizer n) {
        learner_.set_observation_normalizer(std::move(n));
    }
    /// The generators of this process's other shards (shards - 1 of them), for checkpoints.
    std::vector<Rng>& shard_rngs() { return learner_.shard_rngs(); }

private:
    void sample_actions(const Eigen::Ref<const Matrix>& obs, int t);
    std::string update_name() const { return "PPO update " + std::to_string(iterations_ + 1); }

    PpoLearner learner_;
    std::vector<int> step_actions_;  // n_envs x components: the current step's choices
    MaskMatrix open_step_masks_;     // every entry allowed, for naive masking: a step's copies
};

template <Environment E>
Ppo<E>::Ppo(const E& prototype, PpoConfig config, std::uint64_t seed, DataParallel parallel)
    : Base(prototype,
           (config.validate(),
            parallel.validate(config.n_envs, config.normalize_observations, config.n_steps,
                              config.batch_size),
            check_training_memory(
                estimate_training_memory(observation_size_of(prototype),
                                         action_space_of(prototype), config, sizeof(E),
                                         grid_shape_of(prototype)),
                config),
            std::move(config)),
           seed),
      // the same parameters on every rank: initialised with the generator of Rng(seed)
      learner_(ActorCritic(prototype, config_.network), envs_.observation_size(),
               envs_.action_space(), config_, parallel, seed, rng_) {
    if (parallel.rank() > 0) {
        // copy i of rank r has the episode seeds of copy r * n_envs + i of one run
        Rng master(Rng(seed).split());
        for (long long i = 0; i < static_cast<long long>(parallel.rank()) * config_.n_envs; ++i)
            (void)master.split();
        for (auto& r : envs_.episode_rngs()) r = Rng(master.split());
        rng_ = Rng(shard_seed(seed, parallel.first_shard()));
    }
    step_actions_.assign(static_cast<std::size_t>(config_.n_envs * components()), 0);
    envs_.reset();
}

template <Environment E>
IterationStats Ppo<E>::iterate() {
    IterationStats stats = detail::timed_iteration([this] { collect_rollout(); },
                                                   [this](IterationStats& s) { update_policy(s); });
    ++iterations_;
    stats.total_steps = total_steps_;
    stats.value_pass_seconds = learner_.value_pass_seconds();
    stats.episodes = envs_.take_finished_episodes();
    const DataParallel& parallel = learner_.data_parallel();
    if (parallel.ranks() > 1) {
        learner_.share_episodes(stats.episodes, config_.n_envs);
        if (parallel.check_every > 0 && iterations_ % parallel.check_every == 0)
            learner_.check_parameters(iterations_);
    }
    return stats;
}

// ---- Phase 1: collect n_steps transitions from every copy --------------------------------

// An exception while collecting (from the environment, a mask, a non-finite value) discards the
// rollout in progress: the step count goes back to where the iteration began, the episodes it
// finished are dropped, and every copy is reset at the start of the next collection, so a
// trainer that has thrown can be called again. Parameters and optimiser are not touched here.
//
// The rollout buffer holds one block per shard (one block in all without shards), each
// step-major over the shard's copies; every network pass runs on one shard's columns, so a
// shard computes the same bits as a rank of one shard. The networks see the observations
// normalised when normalize_observations is set (the statistics take in each step's first).
template <Environment E>
void Ppo<E>::collect_rollout() {
    auto hooks = detail::step_hooks(
        /* observe */
        [this](int) { return learner_.input(envs_.observations(), PolicyInput::step); },
        /* act */
        [this](const Eigen::Ref<const Matrix>& obs, int t, std::vector<int>&) {
            const FlushDenormals flush(config_.flush_denormals);
            sample_actions(obs, t);
        },
        /* bootstrap */
        [this](int e) {
            return learner_.bootstrap_value(
                learner_.input(envs_.final_observations().col(e), PolicyInput::final));
        },
        /* stepped */ [](int, StepEnd) {});
    Base::collect_or_discard([this] { envs_.reset(); }, [&] {
        detail::collect_steps(envs_, learner_.rollout(), hooks, config_, step_actions_,
                              total_steps_, steps_per_iteration() / config_.n_steps,
                              update_name());
        learner_.finish_collection(learner_.input(envs_.observations(), PolicyInput::last));
    });
}

// Samples every copy's action for rollout step `t`, one shard at a time with the shard's
// generator, and records its log-probability. With conditional masks each component is
// sampled after its mask is known, the mask following the choices before it.
template <Environment E>
void Ppo<E>::sample_actions(const Eigen::Ref<const Matrix>& obs, int t) {
    RolloutBuffer& rollout = learner_.rollout();
    MaskedCategorical& dist = learner_.distribution();
    const int m = rollout.copies_per_block();
    const auto k = static_cast<std::size_t>(components());
    for (int l = 0; l < rollout.blocks; ++l) {
        const int first = l * m;
        const Matrix& logits = learner_.actor_logits(obs.middleCols(first, m));
        detail::draw_actions(envs_, dist, logits, first, m, step_actions_,
                             learner_.shard_rng(l, rng_));
        // Naive masking (one of its two places): the action was drawn under the mask, but its
        // log-probability is recorded under the unmasked logits, as the update will see it.
        if (config_.naive_masking) {
            if (open_step_masks_.cols() != m)
                open_step_masks_.setConstant(action_space().size(), m, true);
            dist.compute(logits, open_step_masks_, action_space().nvec);
        }
        for (int b = 0; b < m; ++b) {
            const std::span<const int> chosen =
                std::span<const int>(step_actions_).subspan((first + b) * k, k);
            const auto slot = static_cast<std::size_t>(rollout.slot(t, first + b));
            rollout.record_log_probs(slot, dist, b, chosen);
        }
    }
}

}  // namespace maskrl
