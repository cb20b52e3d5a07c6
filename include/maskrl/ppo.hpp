#pragma once
/// \file
/// Proximal Policy Optimisation with invalid-action masking (Maskable PPO).
///
/// One call to Ppo::iterate() runs one iteration in three phases, written below in the order
/// they run: (1) collect n_steps transitions from every environment copy, sampling from the
/// masked policy and storing each step's mask; (2) compute GAE advantages; (3) update actor and
/// critic for n_epochs over shuffled minibatches, re-applying the stored masks when
/// log-probabilities are recomputed. The settings (PpoConfig) carry their usual names.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "maskrl/adam.hpp"
#include "maskrl/data_parallel.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/detail/float_mode.hpp"
#include "maskrl/gae.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/observation_normalizer.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/ppo_trainer_base.hpp"
#include "maskrl/ppo_update.hpp"
#include "maskrl/random.hpp"
#include "maskrl/rollout_buffer.hpp"
#include "maskrl/thread_team.hpp"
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
    void update_policy(IterationStats& stats);

    // ---- Settings and state (and PpoTrainerBase's) ------------------------------------------

    using Base::action_space, Base::observation_size, Base::rollout_size;
    /// Steps collected per iteration by all ranks together (what total_steps() advances by).
    long long steps_per_iteration() const { return rollout_size() * parallel_.ranks(); }
    /// How this trainer takes part in data-parallel training.
    const DataParallel& data_parallel() const { return parallel_; }

    /// The policy being trained (a reference: copy it to keep a snapshot).
    ActorCritic& policy() { return policy_; }
    const ActorCritic& policy() const { return policy_; }
    AdamState& actor_optimizer() { return adam_[0]; }
    AdamState& critic_optimizer() { return adam_[1]; }
    /// Adam's states, one per parameter block, named by optimizer_names (a checkpoint stores
    /// part p as section "adam." + optimizer_names[p]).
    std::span<AdamState> optimizers() { return adam_; }
    static constexpr std::array<std::string_view, 2> optimizer_names = {"actor", "critic"};
    /// Replaces the policy's parameters by `loaded`'s (the same shapes; store_training and
    /// restore_training check them), keeping the trainer's precision.
    void set_parameters(const ActorCritic& loaded) {
        policy_.actor().parameters() = loaded.actor().parameters();
        policy_.critic().parameters() = loaded.critic().parameters();
        policy_.actor().refresh_bf16();
        policy_.critic().refresh_bf16();
    }
    /// The running observation statistics (size 0 unless config().normalize_observations).
    const ObservationNormalizer& observation_normalizer() const { return normalizer_; }
    /// Replaces them (a checkpoint's); throws std::invalid_argument on another size.
    void set_observation_normalizer(ObservationNormalizer n) {
        if (n.size() != normalizer_.size())
            throw std::invalid_argument("Ppo::set_observation_normalizer: statistics of " +
                                        std::to_string(n.size()) + " values, the trainer has " +
                                        std::to_string(normalizer_.size()));
        normalizer_ = std::move(n);
    }
    /// The generators of this process's other shards (shards - 1 of them), for checkpoints.
    std::vector<Rng>& shard_rngs() { return shard_rngs_; }

private:
    static constexpr Eigen::Index value_batch = 512;  // columns per critic pass after collection

    void collect_steps();
    void sample_actions(const Eigen::Ref<const Matrix>& obs, int t);
    Eigen::Index slot(int t, int e) const { return rollout_.slot(t, e); }
    float value_of(const Eigen::Ref<const Matrix>& observation);
    Eigen::Ref<const Matrix> policy_input(const Eigen::Ref<const Matrix>& raw, Matrix& scratch,
                                          bool update);
    void compute_advantages();
    void update(IterationStats& stats);
    void update_one_shard(IterationStats& stats);
    void gather(std::span<const Eigen::Index> indices);
    MinibatchLoss minibatch_gradients(Eigen::Index size, IterationStats& stats);
    void clip_and_step(float lr, double actor_sq, double critic_sq);
    std::string update_name() const { return "PPO update " + std::to_string(iterations_ + 1); }
    float explained_variance() const;
    // the data-parallel path (more than one shard in all)
    Rng& shard_rng(int shard) { return shard == 0 ? rng_ : shard_rngs_[shard - 1]; }
    void update_sharded(IterationStats& stats);
    double reduced_sum(double local);
    void share_episodes(std::vector<EpisodeRecord>& episodes);
    void check_parameters();

    DataParallel parallel_;
    ActorCritic policy_;
    std::vector<Rng> shard_rngs_;  // shards 1 and up of this process
    std::vector<std::vector<Eigen::Index>> shard_permutations_;  // per shard, rollout indices
    Vector reduce_buffer_;  // actor gradient, critic gradient, minibatch loss parts
    std::unique_ptr<ThreadTeam> team_;  // products and optimiser; size config_.learner_threads
    std::array<AdamState, 2> adam_;  // actor, critic
    double value_pass_seconds_ = 0;  // the last collection's critic pass (for IterationStats)

    RolloutBuffer rollout_;  // its blocks are the shards
    ObservationNormalizer normalizer_;  // with normalize_observations
    Matrix normalized_step_, normalized_final_, normalized_last_;  // its outputs
    std::vector<int> step_actions_;  // n_envs x components: the current step's choices

    // minibatch scratch
    std::vector<Eigen::Index> permutation_, mb_indices_;
    Matrix mb_observations_, mb_d_logits_, mb_d_values_;
    MaskMatrix mb_masks_;
    // every entry allowed, for naive masking: a minibatch's columns, a step's copies
    MaskMatrix open_masks_, open_step_masks_;
    Vector mb_advantages_, mb_old_log_probs_, mb_old_values_, mb_returns_;
    std::vector<int> mb_actions_;
    Vector column_scratch_;

    MlpWorkspace actor_ws_, critic_ws_, bootstrap_ws_, value_ws_;
    MaskedCategorical dist_;
};

template <Environment E>
Ppo<E>::Ppo(const E& prototype, PpoConfig config, std::uint64_t seed, DataParallel parallel)
    : Base(prototype,
           (config.validate(), parallel.validate(config.n_envs),
            check_training_memory(
                estimate_training_memory(observation_size_of(prototype),
                                         action_space_of(prototype), config, sizeof(E)),
                config),
            std::move(config)),
           seed),
      parallel_(parallel),
      policy_(prototype, config_.network),
      team_(std::make_unique<ThreadTeam>(config_.learner_threads)) {
    if (config_.normalize_observations)
        normalizer_ = ObservationNormalizer(envs_.observation_size(), config_.observation_clip);
    policy_.init(rng_);  // the same parameters on every rank
    if (parallel_.rank() > 0) {
        // copy i of rank r has the episode seeds of copy r * n_envs + i of one run
        Rng master(Rng(seed).split());
        for (long long i = 0; i < static_cast<long long>(parallel_.rank()) * config_.n_envs; ++i)
            (void)master.split();
        for (auto& r : envs_.episode_rngs()) r = Rng(master.split());
        rng_ = Rng(shard_seed(seed, parallel_.first_shard()));
    }
    for (int l = 1; l < parallel_.shards; ++l)
        shard_rngs_.emplace_back(shard_seed(seed, parallel_.first_shard() + l));
    policy_.actor().set_precision(config_.precision);
    policy_.critic().set_precision(config_.precision);
    for (MlpWorkspace* ws : {&actor_ws_, &critic_ws_, &bootstrap_ws_, &value_ws_})
        ws->team = team_.get();
    adam_[0].reset(policy_.actor().parameters().size());
    adam_[1].reset(policy_.critic().parameters().size());
    const Eigen::Index n = rollout_size();
    const Eigen::Index k = components();
    rollout_.resize(observation_size(), action_space(), config_.n_steps, config_.n_envs,
                    parallel_.shards);
    permutation_.resize(n);
    step_actions_.assign(config_.n_envs * k, 0);
    column_scratch_ = Vector::Zero(action_space().size());
    envs_.reset();
}

template <Environment E>
IterationStats Ppo<E>::iterate() {
    IterationStats stats = detail::timed_iteration([this] { collect_rollout(); },
                                                   [this](IterationStats& s) { update_policy(s); });
    ++iterations_;
    stats.total_steps = total_steps_;
    stats.value_pass_seconds = value_pass_seconds_;
    stats.episodes = envs_.take_finished_episodes();
    if (parallel_.ranks() > 1) {
        share_episodes(stats.episodes);
        if (parallel_.check_every > 0 && iterations_ % parallel_.check_every == 0)
            check_parameters();
    }
    return stats;
}

// ---- Phase 1: collect n_steps transitions from every copy --------------------------------

// An exception while collecting (from the environment, a mask, a non-finite value) discards the
// rollout in progress: the step count goes back to where the iteration began, the episodes it
// finished are dropped, and every copy is reset at the start of the next collection, so a
// trainer that has thrown can be called again. Parameters and optimiser are not touched here.
template <Environment E>
void Ppo<E>::collect_rollout() {
    Base::collect_or_discard([this] { envs_.reset(); }, [this] { collect_steps(); });
}

// The rollout buffer holds one block per shard (one block in all without shards), each
// step-major over the shard's copies: the slot of copy e at step t is slot(t, e). A shard's block
// is laid out as a rank of one shard lays out its whole buffer, and every network pass runs on
// one shard's columns, so a shard computes the same bits in either.
template <Environment E>
void Ppo<E>::collect_steps() {
    const int n_envs = config_.n_envs;
    const int per_shard = n_envs / parallel_.shards;
    for (int t = 0; t < config_.n_steps; ++t) {
        // observation_size x n_envs, normalised if asked (the statistics first take it in)
        const Eigen::Ref<const Matrix> obs =
            policy_input(envs_.observations(), normalized_step_, /*update=*/true);
        for (int l = 0; l < parallel_.shards; ++l)
            rollout_.observations.middleCols(slot(t, l * per_shard), per_shard) =
                obs.middleCols(l * per_shard, per_shard);
        {
            const FlushDenormals flush(config_.flush_denormals);
            sample_actions(obs, t);
        }
        for (int l = 0; l < parallel_.shards; ++l)  // the masks as the choices saw them
            rollout_.masks.middleCols(slot(t, l * per_shard), per_shard) =
                envs_.masks().middleCols(l * per_shard, per_shard);
        try {
            envs_.step(step_actions_);
        } catch (const NonFiniteError& err) {
            throw NonFiniteError("PPO update " + std::to_string(iterations_ + 1) +
                                 " (collection): " + err.what());
        }
        for (int e = 0; e < n_envs; ++e) {
            const Eigen::Index i = slot(t, e);
            rollout_.rewards[i] = detail::training_reward(envs_, e, config_);
            rollout_.ends[i] = detail::step_end(envs_, e);
            if (rollout_.ends[i] == StepEnd::truncated)
                rollout_.bootstrap_values[i] = value_of(
                    policy_input(envs_.final_observations().col(e), normalized_final_,
                                 /*update=*/false));
        }
        total_steps_ += static_cast<long long>(n_envs) * parallel_.ranks();
    }
    const FlushDenormals flush(config_.flush_denormals);
    const Eigen::Ref<const Matrix> next =
        policy_input(envs_.observations(), normalized_last_, /*update=*/false);
    for (int l = 0; l < parallel_.shards; ++l) {
        const Matrix& last =
            policy_.critic().forward(next.middleCols(l * per_shard, per_shard), critic_ws_);
        for (int e = 0; e < per_shard; ++e) rollout_.last_values[l * per_shard + e] = last(0, e);
    }
    // The values do not steer the collection, so the critic runs once over the whole rollout
    // in large batches (a matrix product) instead of once per step (a matrix-vector product
    // that reads every weight for one column).
    const Eigen::Index n = static_cast<Eigen::Index>(config_.n_steps) * per_shard;
    const auto value_pass_start = std::chrono::steady_clock::now();
    for (int l = 0; l < parallel_.shards; ++l)
        for (Eigen::Index start = l * n; start < (l + 1) * n; start += value_batch) {
            const Eigen::Index size = std::min(value_batch, (l + 1) * n - start);
            const Matrix& values =
                policy_.critic().forward(rollout_.observations.middleCols(start, size), value_ws_);
            for (Eigen::Index i = 0; i < size; ++i) rollout_.values[start + i] = values(0, i);
        }
    value_pass_seconds_ =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - value_pass_start).count();
}

// Samples every copy's action for rollout step `t`, one shard at a time with the shard's
// generator. With conditional masks each component is sampled after its mask is known, the
// mask following the choices before it.
template <Environment E>
void Ppo<E>::sample_actions(const Eigen::Ref<const Matrix>& obs, int t) {
    const int m = config_.n_envs / parallel_.shards;
    const std::size_t k = static_cast<std::size_t>(components());
    for (int l = 0; l < parallel_.shards; ++l) {
        const int first = l * m;
        Rng& rng = shard_rng(l);
        const Matrix& logits = policy_.actor().forward(obs.middleCols(first, m), actor_ws_);
        detail::draw_actions(envs_, dist_, logits, first, m, step_actions_, rng);
        // Naive masking (one of its two places): the action was drawn under the mask, but its
        // log-probability is recorded under the unmasked logits, as the update will see it.
        if (config_.naive_masking) {
            if (open_step_masks_.cols() != m)
                open_step_masks_.setConstant(action_space().size(), m, true);
            dist_.compute(logits, open_step_masks_, action_space().nvec);
        }
        for (int b = 0; b < m; ++b) {
            const std::span<const int> chosen =
                std::span<const int>(step_actions_).subspan((first + b) * k, k);
            const Eigen::Index i = slot(t, first + b);
            std::copy(chosen.begin(), chosen.end(), rollout_.actions.begin() + i * k);
            rollout_.log_probs[i] = dist_.log_prob(b, chosen);
        }
    }
}

// What the networks see of `raw`: `raw` itself, or with normalize_observations its normalised
// copy in `scratch`, after `raw` has updated the statistics when `update` is set. (`raw` is
// always a block of a matrix, which a Ref binds without a copy, so returning it is safe.)
template <Environment E>
Eigen::Ref<const Matrix> Ppo<E>::policy_input(const Eigen::Ref<const Matrix>& raw,
                                              Matrix& scratch, bool update) {
    if (!config_.normalize_observations) return raw;
    if (update) normalizer_.update(raw);
    normalizer_.normalize(raw, scratch);
    return scratch;
}

template <Environment E>
float Ppo<E>::value_of(const Eigen::Ref<const Matrix>& observation) {
    const FlushDenormals flush(config_.flush_denormals);  // as for every other value
    return policy_.critic().forward(observation, bootstrap_ws_)(0, 0);
}

// ---- Phase 2: advantages ------------------------------------------------------------------

template <Environment E>
void Ppo<E>::update_policy(IterationStats& stats) {
    compute_advantages();
    stats.learning_rate = this->current_learning_rate();
    update(stats);
}

template <Environment E>
void Ppo<E>::compute_advantages() {
    rollout_.compute_advantages(config_.gamma, config_.gae_lambda);
}

// ---- Phase 3: n_epochs of minibatch updates -----------------------------------------------

// The update is detail::run_update's loop; what differs between one shard and several is how
// a minibatch's gradient is computed and reduced, which the two functions below pass in.
template <Environment E>
void Ppo<E>::update(IterationStats& stats) {
    const FlushDenormals flush(config_.flush_denormals);
    if (parallel_.total_shards() > 1)
        update_sharded(stats);
    else
        update_one_shard(stats);
    stats.explained_variance = explained_variance();
}

// One shard: the minibatch is batch_size samples of the rollout, shuffled by the trainer's
// generator (the order carries over from epoch to epoch, as sb3's does); the gradient norm for
// the clip comes from the backward pass (each block's norm taken while it was in cache), and
// the clip's scale is applied inside the Adam pass, so the gradients are read only once more.
template <Environment E>
void Ppo<E>::update_one_shard(IterationStats& stats) {
    for (Eigen::Index i = 0; i < rollout_size(); ++i) permutation_[i] = i;
    const auto gradients = [&](Eigen::Index start, Eigen::Index size) {
        gather(std::span<const Eigen::Index>(permutation_).subspan(
            static_cast<std::size_t>(start), static_cast<std::size_t>(size)));
        if (config_.normalize_advantage && size > 1) detail::normalize_advantages(mb_advantages_);
        const MinibatchLoss r = minibatch_gradients(size, stats);
        // the entropy sum in float, as this path always took it
        return detail::MinibatchOutcome{r.policy_loss, r.value_loss,
                                        r.entropy * static_cast<float>(size), r.approx_kl,
                                        static_cast<double>(r.clipped), size};
    };
    const auto step = [&] {
        const auto step_start = std::chrono::steady_clock::now();
        clip_and_step(stats.learning_rate, policy_.actor().gradient_squared_norm(actor_ws_),
                      policy_.critic().gradient_squared_norm(critic_ws_));
        stats.optimiser_seconds += detail::seconds_since(step_start);
    };
    detail::run_update(
        config_, rollout_size(), config_.batch_size,
        [&] { detail::shuffle_in_place(permutation_, rng_); }, gradients, step, stats);
}

// Several shards (in this process, in other ranks, or both). Each minibatch is the union of
// every shard's part (batch_size samples of its own rollout block, in the order its own
// generator shuffled them). Advantages are normalised with the union's mean and standard
// deviation; each shard's gradient is computed alone and the gradients are added in shard
// order (this process's shards one after the other, then the ranks through the reducer, in
// rank order), so K shards in one process and K ranks of one shard compute the same bits. The
// clip and Adam then see the mean of the shards' gradients.
template <Environment E>
void Ppo<E>::update_sharded(IterationStats& stats) {
    const int shards = parallel_.shards, total_shards = parallel_.total_shards();
    const Eigen::Index n = rollout_.block_size();
    const Eigen::Index actor_size = policy_.actor().parameters().size();
    const Eigen::Index critic_size = policy_.critic().parameters().size();
    constexpr Eigen::Index loss_parts = 5;  // policy, value, entropy, approx KL, clipped
    reduce_buffer_.resize(actor_size + critic_size + loss_parts);
    auto actor_part = reduce_buffer_.segment(0, actor_size);
    auto critic_part = reduce_buffer_.segment(actor_size, critic_size);
    auto loss_part = reduce_buffer_.tail(loss_parts);
    const float inv_shards = 1.0f / static_cast<float>(total_shards);
    shard_permutations_.resize(static_cast<std::size_t>(shards));
    const auto shuffle = [&] {
        for (int l = 0; l < shards; ++l) {
            // the shard's samples in its own order (step, then copy), shuffled by its generator
            auto& perm = shard_permutations_[static_cast<std::size_t>(l)];
            perm.resize(static_cast<std::size_t>(n));
            for (Eigen::Index p = 0; p < n; ++p) perm[p] = l * n + p;  // its block
            detail::shuffle_in_place(perm, shard_rng(l));
        }
    };
    const auto gradients = [&](Eigen::Index start, Eigen::Index size) {
        const auto part = [&](int l) {
            return std::span<const Eigen::Index>(shard_permutations_[l])
                .subspan(static_cast<std::size_t>(start), static_cast<std::size_t>(size));
        };
        const double union_size = static_cast<double>(size) * total_shards;
        const bool normalize = config_.normalize_advantage && union_size > 1;
        float mean = 0, scale = 1;
        if (normalize) {
            const auto sum_over_shards = [&](auto&& term) {
                double sum = 0;
                for (int l = 0; l < shards; ++l) {
                    double s = 0;
                    for (const Eigen::Index i : part(l)) s += term(rollout_.advantages[i]);
                    sum += s;
                }
                return reduced_sum(sum);
            };
            const double m = sum_over_shards([](double a) { return a; }) / union_size;
            // unbiased standard deviation, as torch.std
            const double squares = sum_over_shards([m](double a) { return (a - m) * (a - m); });
            const double sd = std::sqrt(squares / (union_size - 1));
            mean = static_cast<float>(m);
            scale = 1.0f / (static_cast<float>(sd) + 1e-8f);
        }
        for (int l = 0; l < shards; ++l) {
            gather(part(l));
            if (normalize) mb_advantages_.array() = (mb_advantages_.array() - mean) * scale;
            const MinibatchLoss r = minibatch_gradients(size, stats);
            const float parts[loss_parts] = {r.policy_loss, r.value_loss, r.entropy,
                                             r.approx_kl, static_cast<float>(r.clipped)};
            if (l == 0) {
                actor_part = policy_.actor().gradients();
                critic_part = policy_.critic().gradients();
                for (Eigen::Index k = 0; k < loss_parts; ++k) loss_part(k) = parts[k];
            } else {
                actor_part += policy_.actor().gradients();
                critic_part += policy_.critic().gradients();
                for (Eigen::Index k = 0; k < loss_parts; ++k) loss_part(k) += parts[k];
            }
        }
        if (parallel_.ranks() > 1)
            parallel_.reducer->sum(std::span<float>(
                reduce_buffer_.data(), static_cast<std::size_t>(reduce_buffer_.size())));
        // every rank sees the same sums, so all stop at the same target_kl test
        // (the shards' entropies are means over `size` samples each)
        return detail::MinibatchOutcome{loss_part(0) * inv_shards, loss_part(1) * inv_shards,
                                        static_cast<double>(loss_part(2)) * size,
                                        loss_part(3) * inv_shards, loss_part(4),
                                        size * total_shards};
    };
    const auto step = [&] {
        const auto step_start = std::chrono::steady_clock::now();
        policy_.actor().gradients() = actor_part * inv_shards;
        policy_.critic().gradients() = critic_part * inv_shards;
        clip_and_step(stats.learning_rate, detail::serial_squared_norm(policy_.actor().gradients()),
                      detail::serial_squared_norm(policy_.critic().gradients()));
        stats.optimiser_seconds += detail::seconds_since(step_start);
    };
    detail::run_update(config_, n, config_.batch_size, shuffle, gradients, step, stats);
}

template <Environment E>
void Ppo<E>::gather(std::span<const Eigen::Index> indices) {
    const auto size = static_cast<Eigen::Index>(indices.size());
    if (mb_observations_.cols() != size) {
        mb_observations_.resize(observation_size(), size);
        mb_masks_.resize(action_space().size(), size);
        mb_d_logits_.resize(action_space().size(), size);
        mb_d_values_.resize(1, size);
        mb_advantages_.resize(size);
        mb_old_log_probs_.resize(size);
        mb_old_values_.resize(size);
        mb_returns_.resize(size);
        mb_actions_.resize(static_cast<std::size_t>(size * components()));
    }
    mb_indices_.resize(size);
    for (Eigen::Index b = 0; b < size; ++b) {
        const Eigen::Index i = indices[static_cast<std::size_t>(b)];
        mb_indices_[b] = i;
        mb_observations_.col(b) = rollout_.observations.col(i);
        mb_masks_.col(b) = rollout_.masks.col(i);
        mb_advantages_(b) = rollout_.advantages[i];
    }
}

// A minibatch's forward pass, loss and backward pass (gradients overwritten).
template <Environment E>
MinibatchLoss Ppo<E>::minibatch_gradients(Eigen::Index size, IterationStats& stats) {
    const auto forward_start = std::chrono::steady_clock::now();
    const Matrix& logits = policy_.actor().forward(mb_observations_, actor_ws_);
    const Matrix& values = policy_.critic().forward(mb_observations_, critic_ws_);
    stats.products_seconds += detail::seconds_since(forward_start);
    // Where masking enters the update: the stored masks are applied again to the recomputed
    // log-probabilities and entropy; naive masking (its other place) leaves them out.
    if (config_.naive_masking) {
        if (open_masks_.cols() != size)
            open_masks_.setConstant(action_space().size(), size, true);
        dist_.compute(logits, open_masks_, action_space().nvec);
    } else {
        dist_.compute(logits, mb_masks_, action_space().nvec);
    }
    for (Eigen::Index b = 0; b < size; ++b) {
        const Eigen::Index i = mb_indices_[b];
        const Eigen::Index k = components();
        std::copy_n(rollout_.actions.begin() + i * k, k, mb_actions_.begin() + b * k);
        mb_old_log_probs_(b) = rollout_.log_probs[i];
        mb_old_values_(b) = rollout_.values[i];
        mb_returns_(b) = rollout_.returns[i];
    }
    const MinibatchLoss r = ppo_loss(dist_, values, mb_actions_, mb_old_log_probs_,
                                     mb_advantages_, mb_returns_, mb_old_values_, config_,
                                     mb_d_logits_, mb_d_values_, column_scratch_);
    detail::check_finite(r, update_name());
    const auto backward_start = std::chrono::steady_clock::now();
    policy_.actor().backward(mb_d_logits_, actor_ws_, GradientMode::overwrite);
    policy_.critic().backward(mb_d_values_, critic_ws_, GradientMode::overwrite);
    stats.products_seconds += detail::seconds_since(backward_start);
    return r;
}

// The clip (from the two squared norms) and both Adam steps; in bf16 a step also writes its
// network's bf16 copy, in the same pass over memory.
template <Environment E>
void Ppo<E>::clip_and_step(float lr, double actor_sq, double critic_sq) {
    const detail::ClipScales scales = detail::clip_scales(config_, actor_sq, critic_sq,
                                                          update_name());
    const AdamConfig adam{.eps = config_.adam_eps};
    adam_step(policy_.actor().parameters(), policy_.actor().gradients(), adam_[0], lr, adam,
              scales.actor, team_.get(), policy_.actor().bf16_parameters());
    adam_step(policy_.critic().parameters(), policy_.critic().gradients(), adam_[1], lr, adam,
              scales.critic, team_.get(), policy_.critic().bf16_parameters());
}

template <Environment E>
float Ppo<E>::explained_variance() const {
    // over every rank's rollout: the sums are shared
    return detail::explained_variance(rollout_.returns, rollout_.values, parallel_.ranks(),
                                      [this](double* sums, std::size_t count) {
                                          if (parallel_.ranks() > 1)
                                              parallel_.reducer->sum(std::span<double>(sums, count));
                                      });
}

// This process's part of a sum (its shards' parts already added in order), added to the other
// ranks' parts in rank order.
template <Environment E>
double Ppo<E>::reduced_sum(double local) {
    if (parallel_.ranks() > 1) parallel_.reducer->sum(std::span<double>(&local, 1));
    return local;
}

// Every rank's finished episodes, in rank order, each with its copy's index in all ranks.
template <Environment E>
void Ppo<E>::share_episodes(std::vector<EpisodeRecord>& episodes) {
    static_assert(std::is_trivially_copyable_v<EpisodeRecord>);
    for (auto& e : episodes) e.env_index += parallel_.rank() * config_.n_envs;
    const auto* bytes = reinterpret_cast<const unsigned char*>(episodes.data());
    const auto all = parallel_.reducer->all_gather(
        std::span<const unsigned char>(bytes, episodes.size() * sizeof(EpisodeRecord)));
    episodes.clear();
    for (const auto& part : all) {
        if (part.size() % sizeof(EpisodeRecord) != 0)
            throw DataParallelError("a rank sent " + std::to_string(part.size()) +
                                    " bytes of episode records");
        const std::size_t count = part.size() / sizeof(EpisodeRecord);
        const std::size_t at = episodes.size();
        episodes.resize(at + count);
        std::memcpy(episodes.data() + at, part.data(), part.size());
    }
}

// Compares a checksum of every rank's parameters; a mismatch is an error on every rank.
template <Environment E>
void Ppo<E>::check_parameters() {
    const auto bytes_of = [](const Vector& v) {
        return std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(v.data()),
                                              static_cast<std::size_t>(v.size()) * sizeof(float));
    };
    std::uint64_t hash = fnv1a(bytes_of(policy_.actor().parameters()));
    hash = fnv1a(bytes_of(policy_.critic().parameters()), hash);
    unsigned char mine[sizeof hash];
    std::memcpy(mine, &hash, sizeof hash);
    const auto all = parallel_.reducer->all_gather(mine);
    std::string listing;
    bool same = true;
    for (std::size_t r = 0; r < all.size(); ++r) {
        std::uint64_t h = 0;
        if (all[r].size() == sizeof h) std::memcpy(&h, all[r].data(), sizeof h);
        same = same && all[r] == all[0];
        char line[64];
        std::snprintf(line, sizeof line, "%srank %zu %016llx", r ? ", " : "", r,
                      static_cast<unsigned long long>(h));
        listing += line;
    }
    if (!same)
        throw DataParallelError("PPO update " + std::to_string(iterations_) +
                                ": the ranks' parameters differ (checksums: " + listing + ")");
}

}  // namespace maskrl
