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
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "maskrl/adam.hpp"
#include "maskrl/data_parallel.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/float_mode.hpp"
#include "maskrl/gae.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/random.hpp"
#include "maskrl/thread_team.hpp"
#include "maskrl/training_memory.hpp"
#include "maskrl/vec_env.hpp"

namespace maskrl {

/// What one iteration reports (fixed names, as the usual PPO logs).
struct IterationStats {
    long long total_steps = 0;        ///< environment steps so far (all copies)
    float learning_rate = 0.0f;       ///< rate used in this update
    float policy_loss = 0.0f;         ///< mean clipped surrogate loss
    float value_loss = 0.0f;          ///< mean squared value error
    float entropy = 0.0f;             ///< mean entropy of the masked policy
    float entropy_loss = 0.0f;        ///< -entropy, as sb3 logs it
    float approx_kl = 0.0f;           ///< mean (ratio - 1) - log ratio, last epoch
    float clip_fraction = 0.0f;       ///< share of samples with |ratio - 1| > clip_range
    float explained_variance = 0.0f;  ///< 1 - Var(returns - values) / Var(returns)
    int epochs_run = 0;               ///< epochs completed (fewer when target_kl stopped them)
    double collect_seconds = 0.0;     ///< wall time of the collection phase
    double update_seconds = 0.0;      ///< wall time of the update phase (advantages included)
    /// Parts of the two phases (a breakdown; the rest of each phase is what these leave):
    double value_pass_seconds = 0.0;  ///< collection: the critic over the whole rollout
    double products_seconds = 0.0;    ///< update: forward and backward of both networks
    double optimiser_seconds = 0.0;   ///< update: gradient clip and both Adam steps
    std::vector<EpisodeRecord> episodes;  ///< episodes finished during the collection
};

struct MinibatchLoss;  // the loss of one minibatch, defined with phase 3 below

namespace detail {

/// The loss statistics of one update, summed over its minibatches (IterationStats' means).
struct UpdateTotals {
    double policy_loss = 0, value_loss = 0, entropy = 0, clipped = 0;
    long long minibatches = 0, samples = 0;

    /// One minibatch of `size` samples: its mean losses, its entropy summed over the samples,
    /// and its clipped samples.
    void add(double policy, double value, double entropy_sum, double clipped_count,
             long long size) {
        policy_loss += policy;
        value_loss += value;
        entropy += entropy_sum;
        clipped += clipped_count;
        samples += size;
        ++minibatches;
    }
    void write(IterationStats& stats) const {
        if (minibatches == 0) return;
        stats.policy_loss = static_cast<float>(policy_loss / minibatches);
        stats.value_loss = static_cast<float>(value_loss / minibatches);
        stats.entropy = static_cast<float>(entropy / samples);
        stats.entropy_loss = -stats.entropy;
        stats.clip_fraction = static_cast<float>(clipped / samples);
    }
};

/// The learning rate of `config`'s schedule after `total_steps` steps.
inline float scheduled_learning_rate(const PpoConfig& config, long long total_steps) {
    if (config.lr_schedule == LrSchedule::constant) return config.learning_rate;
    const double remaining =
        1.0 - static_cast<double>(total_steps) / static_cast<double>(config.lr_horizon);
    return static_cast<float>(config.learning_rate * std::max(0.0, remaining));
}

/// Normalises a minibatch's advantages to mean 0 and (unbiased, as torch.std) deviation 1.
inline void normalize_advantages(Vector& advantages) {
    const auto size = advantages.size();
    const float mean = advantages.mean();
    const float var = (advantages.array() - mean).square().sum() / static_cast<float>(size - 1);
    advantages.array() = (advantages.array() - mean) / (std::sqrt(var) + 1e-8f);
}

/// The gradient's scale for a squared norm, as torch's clip_grad_norm_: max_norm / (norm +
/// 1e-6) when the norm exceeds max_norm, else 1.
inline float clip_scale(double squared, float max_norm) {
    const float norm = static_cast<float>(std::sqrt(squared));
    return norm > max_norm ? max_norm / (norm + 1e-6f) : 1.0f;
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

/// Fisher-Yates over `order` with `rng`.
inline void shuffle_in_place(std::vector<Eigen::Index>& order, Rng& rng) {
    for (Eigen::Index i = static_cast<Eigen::Index>(order.size()) - 1; i > 0; --i)
        std::swap(order[i], order[rng.below(static_cast<std::uint64_t>(i) + 1)]);
}

}  // namespace detail

/// Maskable PPO on copies of environment `E`.
template <Environment E>
class Ppo {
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

    // ---- Settings and state ---------------------------------------------------------------

    /// Observation values per copy.
    int observation_size() const { return envs_.observation_size(); }
    /// The environment's action space.
    const ActionSpace& action_space() const { return envs_.action_space(); }

    /// Steps collected per iteration by this process (all its copies).
    long long rollout_size() const {
        return static_cast<long long>(config_.n_steps) * config_.n_envs;
    }
    /// Steps collected per iteration by all ranks together (what total_steps() advances by).
    long long steps_per_iteration() const { return rollout_size() * parallel_.ranks(); }
    /// How this trainer takes part in data-parallel training.
    const DataParallel& data_parallel() const { return parallel_; }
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

    /// The policy being trained (a reference: copy it to keep a snapshot).
    ActorCritic& policy() { return policy_; }
    const ActorCritic& policy() const { return policy_; }
    /// The environment copies (`envs().env(i)` is copy i).
    VecEnv<E>& envs() { return envs_; }
    AdamState& actor_optimizer() { return actor_adam_; }
    AdamState& critic_optimizer() { return critic_adam_; }
    /// The trainer's generator (sampling, shuffling; of the first shard), for checkpoints.
    Rng& rng() { return rng_; }
    /// The generators of this process's other shards (shards - 1 of them), for checkpoints.
    std::vector<Rng>& shard_rngs() { return shard_rngs_; }
    long long total_steps() const { return total_steps_; }
    long long iterations() const { return iterations_; }
    /// Restores counters when resuming from a checkpoint.
    void set_progress(long long total_steps, long long iterations) {
        total_steps_ = total_steps;
        iterations_ = iterations;
    }

private:
    static constexpr Eigen::Index value_batch = 512;  // columns per critic pass after collection

    int components() const { return action_space().components(); }
    void collect_steps();
    void sample_actions(const Eigen::Ref<const Matrix>& obs, int t);
    /// Where copy e's transition of step t lies in the rollout buffer.
    Eigen::Index slot(int t, int e) const {
        const int m = config_.n_envs / parallel_.shards;
        return static_cast<Eigen::Index>(e / m) * config_.n_steps * m +
               static_cast<Eigen::Index>(t) * m + e % m;
    }
    float value_of(const Eigen::Ref<const Matrix>& observation);
    void compute_advantages();
    void update(IterationStats& stats);
    void gather(std::span<const Eigen::Index> indices);
    void normalize_minibatch_advantages();
    MinibatchLoss minibatch_gradients(Eigen::Index size, IterationStats& stats);
    void clip_and_step(float lr);
    void clip_and_step(float lr, double actor_sq, double critic_sq);
    float explained_variance() const;
    // the data-parallel path (more than one shard in all)
    Rng& shard_rng(int shard) { return shard == 0 ? rng_ : shard_rngs_[shard - 1]; }
    void update_sharded(IterationStats& stats);
    double reduced_sum(double local);
    void share_episodes(std::vector<EpisodeRecord>& episodes);
    void check_parameters();

    PpoConfig config_;
    DataParallel parallel_;
    VecEnv<E> envs_;
    ActorCritic policy_;
    Rng rng_;
    std::vector<Rng> shard_rngs_;  // shards 1 and up of this process
    std::vector<std::vector<Eigen::Index>> shard_permutations_;  // per shard, rollout indices
    Vector reduce_buffer_;  // actor gradient, critic gradient, minibatch loss parts
    std::unique_ptr<ThreadTeam> team_;  // products and optimiser; size config_.learner_threads
    AdamState actor_adam_, critic_adam_;
    long long total_steps_ = 0;
    long long iterations_ = 0;
    bool envs_need_reset_ = false;  // a collection threw: reset every copy before the next one
    double value_pass_seconds_ = 0;  // the last collection's critic pass (for IterationStats)

    // rollout buffer, step-major (index t * n_envs + e)
    Matrix rollout_observations_;  // observation_size x rollout
    MaskMatrix rollout_masks_;     // action_count x rollout
    std::vector<int> actions_;
    std::vector<float> log_probs_, values_, rewards_, bootstrap_values_, advantages_, returns_;
    std::vector<StepEnd> ends_;
    std::vector<float> last_values_;
    std::vector<int> step_actions_;

    // minibatch scratch
    std::vector<Eigen::Index> permutation_, mb_indices_;
    Matrix mb_observations_, mb_d_logits_, mb_d_values_;
    MaskMatrix mb_masks_;
    Vector mb_advantages_, mb_old_log_probs_, mb_old_values_, mb_returns_;
    std::vector<int> mb_actions_;
    Vector column_scratch_;

    MlpWorkspace actor_ws_, critic_ws_, bootstrap_ws_, value_ws_;
    MaskedCategorical dist_;
};

template <Environment E>
Ppo<E>::Ppo(const E& prototype, PpoConfig config, std::uint64_t seed, DataParallel parallel)
    : config_((config.validate(),
               check_training_memory(
                   estimate_training_memory(observation_size_of(prototype),
                                            action_space_of(prototype), config, sizeof(E)),
                   config),
               std::move(config))),
      parallel_((parallel.validate(config_.n_envs), parallel)),
      envs_(std::vector<E>(config_.n_envs, prototype), Rng(seed).split(), config_.env_threads),
      policy_(envs_.observation_size(), envs_.action_space(), config_.network),
      rng_(seed),
      team_(std::make_unique<ThreadTeam>(config_.learner_threads)) {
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
    actor_adam_.reset(policy_.actor().parameters().size());
    critic_adam_.reset(policy_.critic().parameters().size());
    const Eigen::Index n = rollout_size();
    const Eigen::Index k = components();
    rollout_observations_.resize(observation_size(), n);
    rollout_masks_.resize(action_space().size(), n);
    actions_.assign(n * k, 0);
    log_probs_.assign(n, 0.0f);
    values_.assign(n, 0.0f);
    rewards_.assign(n, 0.0f);
    ends_.assign(n, StepEnd::none);
    bootstrap_values_.assign(n, 0.0f);
    advantages_.assign(n, 0.0f);
    returns_.assign(n, 0.0f);
    last_values_.assign(config_.n_envs, 0.0f);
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
    detail::collect_or_discard(total_steps_, envs_need_reset_, envs_, [this] {
        if (envs_need_reset_) {
            envs_.reset();
            envs_need_reset_ = false;
        }
        collect_steps();
    });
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
        const auto obs = envs_.observations();  // observation_size x n_envs
        for (int l = 0; l < parallel_.shards; ++l)
            rollout_observations_.middleCols(slot(t, l * per_shard), per_shard) =
                obs.middleCols(l * per_shard, per_shard);
        {
            const FlushDenormals flush(config_.flush_denormals);
            sample_actions(obs, t);
        }
        for (int l = 0; l < parallel_.shards; ++l)  // the masks as the choices saw them
            rollout_masks_.middleCols(slot(t, l * per_shard), per_shard) =
                envs_.masks().middleCols(l * per_shard, per_shard);
        try {
            envs_.step(step_actions_);
        } catch (const NonFiniteError& err) {
            throw NonFiniteError("PPO update " + std::to_string(iterations_ + 1) +
                                 " (collection): " + err.what());
        }
        for (int e = 0; e < n_envs; ++e) {
            const Eigen::Index i = slot(t, e);
            rewards_[i] = envs_.rewards()(e) * config_.reward_scale;
            ends_[i] = detail::step_end(envs_, e);
            if (ends_[i] == StepEnd::truncated)
                bootstrap_values_[i] = value_of(envs_.final_observations().col(e));
        }
        total_steps_ += static_cast<long long>(n_envs) * parallel_.ranks();
    }
    const FlushDenormals flush(config_.flush_denormals);
    for (int l = 0; l < parallel_.shards; ++l) {
        const Matrix& last = policy_.critic().forward(
            envs_.observations().middleCols(l * per_shard, per_shard), critic_ws_);
        for (int e = 0; e < per_shard; ++e) last_values_[l * per_shard + e] = last(0, e);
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
                policy_.critic().forward(rollout_observations_.middleCols(start, size), value_ws_);
            for (Eigen::Index i = 0; i < size; ++i) values_[start + i] = values(0, i);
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
        for (int b = 0; b < m; ++b) {
            const std::span<const int> chosen =
                std::span<const int>(step_actions_).subspan((first + b) * k, k);
            const Eigen::Index i = slot(t, first + b);
            std::copy(chosen.begin(), chosen.end(), actions_.begin() + i * k);
            log_probs_[i] = dist_.log_prob(b, chosen);
        }
    }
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
    stats.learning_rate = current_learning_rate();
    update(stats);
}

template <Environment E>
void Ppo<E>::compute_advantages() {
    // one shard's block at a time (step-major over its copies)
    const int m = config_.n_envs / parallel_.shards;
    const auto n = static_cast<std::size_t>(config_.n_steps) * static_cast<std::size_t>(m);
    for (int l = 0; l < parallel_.shards; ++l) {
        const std::size_t at = static_cast<std::size_t>(l) * n;
        const auto part = [&](auto& v) { return std::span(v).subspan(at, n); };
        compute_gae(std::span<const float>(rewards_).subspan(at, n),
                    std::span<const float>(values_).subspan(at, n),
                    std::span<const StepEnd>(ends_).subspan(at, n),
                    std::span<const float>(bootstrap_values_).subspan(at, n),
                    std::span<const float>(last_values_)
                        .subspan(static_cast<std::size_t>(l * m), static_cast<std::size_t>(m)),
                    m, config_.gamma, config_.gae_lambda, part(advantages_), part(returns_));
    }
}

// ---- Phase 3: n_epochs of minibatch updates -----------------------------------------------

/// The PPO loss of one minibatch and its parts.
struct MinibatchLoss {
    float policy_loss = 0;   ///< -mean(min(ratio A, clip(ratio) A))
    float value_loss = 0;    ///< mean((V' - R)^2), V' the (optionally clipped) prediction
    float entropy = 0;       ///< mean entropy of the masked distributions
    float approx_kl = 0;     ///< mean((ratio - 1) - log ratio)
    long long clipped = 0;   ///< samples with |ratio - 1| > clip_range
    /// The total loss that is minimised.
    float total(const PpoConfig& c) const {
        return policy_loss - c.ent_coef * entropy + c.vf_coef * value_loss;
    }
};

/// Evaluates the PPO loss
///   L = -mean(min(ratio A, clip(ratio) A)) - ent_coef mean(H) + vf_coef mean((V' - R)^2)
/// for one minibatch of B samples and writes its gradients with respect to the actor's logits
/// (`d_loss_d_logits`: actions x B) and the critic's outputs (`d_loss_d_values`: 1 x B).
/// `dist` holds the current masked distributions, `values` the current values (1 x B); the
/// other inputs are per sample (`actions`: one choice per component, B x components);
/// `scratch` is an `actions` vector.
inline MinibatchLoss ppo_loss(const MaskedCategorical& dist, const Eigen::Ref<const Matrix>& values,
                              std::span<const int> actions, const Vector& old_log_probs,
                              const Vector& advantages, const Vector& returns,
                              const Vector& old_values, const PpoConfig& config,
                              Matrix& d_loss_d_logits, Matrix& d_loss_d_values, Vector& scratch) {
    MinibatchLoss r;
    const Eigen::Index size = values.cols();
    const float inv_b = 1.0f / static_cast<float>(size);
    const float clip = config.clip_range;
    double kl = 0, policy_loss = 0, value_loss = 0, entropy = 0;
    const auto k = static_cast<std::size_t>(dist.components());
    for (Eigen::Index b = 0; b < size; ++b) {
        const std::span<const int> action = actions.subspan(static_cast<std::size_t>(b) * k, k);
        const float advantage = advantages(b);
        const float log_ratio = dist.log_prob(b, action) - old_log_probs(b);
        const float ratio = std::exp(log_ratio);
        const float clipped_ratio = std::clamp(ratio, 1.0f - clip, 1.0f + clip);
        const float surrogate = ratio * advantage;
        const float clipped_surrogate = clipped_ratio * advantage;
        policy_loss -= std::min(surrogate, clipped_surrogate);
        const bool ratio_inside = ratio >= 1.0f - clip && ratio <= 1.0f + clip;
        if (!ratio_inside) ++r.clipped;
        kl += (ratio - 1.0f) - log_ratio;
        entropy += dist.entropy(b);
        // d_loss_d_log_prob = d_loss_d_ratio * d_ratio_d_log_prob: where the min takes the
        // unclipped term (or the clip is inactive) d(-ratio A)/d ratio = -A and
        // d ratio / d log_prob = ratio; on the clipped side the gradient is 0.
        const bool unclipped_active = surrogate <= clipped_surrogate || ratio_inside;
        const float d_loss_d_log_prob = unclipped_active ? -advantage * ratio * inv_b : 0.0f;
        auto d_logits = d_loss_d_logits.col(b);
        dist.d_log_prob_d_logits(b, action, d_logits);
        d_logits *= d_loss_d_log_prob;
        // d(-ent_coef mean H)/dz = -ent_coef / B * dH/dz
        dist.d_entropy_d_logits(b, scratch);
        d_logits -= (config.ent_coef * inv_b) * scratch;
        // value: V' = V, or old V + clip(V - old V, -c, c)
        const float value = values(0, b);
        float prediction = value;
        bool value_passes = true;
        if (config.clip_range_vf) {
            const float c = *config.clip_range_vf;
            const float delta = value - old_values(b);
            prediction = old_values(b) + std::clamp(delta, -c, c);
            value_passes = delta >= -c && delta <= c;
        }
        const float error = prediction - returns(b);
        value_loss += error * error;
        // d(vf_coef mean (V' - R)^2)/dV = 2 vf_coef (V' - R) / B * dV'/dV
        d_loss_d_values(0, b) = value_passes ? 2.0f * config.vf_coef * error * inv_b : 0.0f;
    }
    r.policy_loss = static_cast<float>(policy_loss * inv_b);
    r.value_loss = static_cast<float>(value_loss * inv_b);
    r.entropy = static_cast<float>(entropy * inv_b);
    r.approx_kl = static_cast<float>(kl * inv_b);
    return r;
}

template <Environment E>
void Ppo<E>::update(IterationStats& stats) {
    if (parallel_.total_shards() > 1) return update_sharded(stats);
    const FlushDenormals flush(config_.flush_denormals);
    const Eigen::Index n = rollout_size();
    const float lr = stats.learning_rate;
    for (Eigen::Index i = 0; i < n; ++i) permutation_[i] = i;
    detail::UpdateTotals totals;
    bool keep_training = true;
    for (int epoch = 0; epoch < config_.n_epochs && keep_training; ++epoch) {
        detail::shuffle_in_place(permutation_, rng_);
        double kl_sum = 0;
        long long kl_count = 0;
        for (Eigen::Index start = 0; start < n; start += config_.batch_size) {
            const Eigen::Index size = std::min<Eigen::Index>(config_.batch_size, n - start);
            gather(std::span<const Eigen::Index>(permutation_).subspan(
                static_cast<std::size_t>(start), static_cast<std::size_t>(size)));
            if (config_.normalize_advantage && size > 1) normalize_minibatch_advantages();
            const MinibatchLoss r = minibatch_gradients(size, stats);
            kl_sum += r.approx_kl;
            ++kl_count;
            if (config_.target_kl && r.approx_kl > 1.5f * *config_.target_kl) {
                keep_training = false;
                break;
            }
            const auto step_start = std::chrono::steady_clock::now();
            clip_and_step(lr);
            stats.optimiser_seconds +=
                std::chrono::duration<double>(std::chrono::steady_clock::now() - step_start)
                    .count();
            totals.add(r.policy_loss, r.value_loss, r.entropy * size,
                       static_cast<double>(r.clipped), size);
        }
        stats.approx_kl = kl_count ? static_cast<float>(kl_sum / kl_count) : 0.0f;
        if (keep_training) ++stats.epochs_run;
    }
    totals.write(stats);
    stats.explained_variance = explained_variance();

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
        mb_observations_.col(b) = rollout_observations_.col(i);
        mb_masks_.col(b) = rollout_masks_.col(i);
        mb_advantages_(b) = advantages_[i];
    }
}

template <Environment E>
void Ppo<E>::normalize_minibatch_advantages() {
    detail::normalize_advantages(mb_advantages_);
}

template <Environment E>
MinibatchLoss Ppo<E>::minibatch_gradients(Eigen::Index size, IterationStats& stats) {
    using clock = std::chrono::steady_clock;
    const auto forward_start = clock::now();
    const Matrix& logits = policy_.actor().forward(mb_observations_, actor_ws_);
    const Matrix& values = policy_.critic().forward(mb_observations_, critic_ws_);
    stats.products_seconds += std::chrono::duration<double>(clock::now() - forward_start).count();
    dist_.compute(logits, mb_masks_, action_space().nvec);
    for (Eigen::Index b = 0; b < size; ++b) {
        const Eigen::Index i = mb_indices_[b];
        const Eigen::Index k = components();
        std::copy_n(actions_.begin() + i * k, k, mb_actions_.begin() + b * k);
        mb_old_log_probs_(b) = log_probs_[i];
        mb_old_values_(b) = values_[i];
        mb_returns_(b) = returns_[i];
    }
    const MinibatchLoss r = ppo_loss(dist_, values, mb_actions_, mb_old_log_probs_,
                                     mb_advantages_, mb_returns_, mb_old_values_, config_,
                                     mb_d_logits_, mb_d_values_, column_scratch_);
    if (!std::isfinite(r.policy_loss) || !std::isfinite(r.value_loss) ||
        !std::isfinite(r.entropy))
        throw NonFiniteLossError(
            "PPO update " + std::to_string(iterations_ + 1) + ": non-finite loss (policy " +
            std::to_string(r.policy_loss) + ", value " + std::to_string(r.value_loss) +
            ", entropy " + std::to_string(r.entropy) + ")");
    const auto backward_start = clock::now();
    policy_.actor().backward(mb_d_logits_, actor_ws_, GradientMode::overwrite);
    policy_.critic().backward(mb_d_values_, critic_ws_, GradientMode::overwrite);
    stats.products_seconds +=
        std::chrono::duration<double>(clock::now() - backward_start).count();
    return r;

}

// Clips the gradient norm and takes the Adam steps. The norm comes from the backward pass (each
// block's norm taken while it was in cache) and the clip's scale is applied inside the Adam
// pass, so after the backward the gradients are read only once.
template <Environment E>
void Ppo<E>::clip_and_step(float lr) {
    clip_and_step(lr, policy_.actor().gradient_squared_norm(actor_ws_),
                  policy_.critic().gradient_squared_norm(critic_ws_));
}

template <Environment E>
void Ppo<E>::clip_and_step(float lr, double actor_sq, double critic_sq) {
    const Vector& actor_g = policy_.actor().gradients();
    const Vector& critic_g = policy_.critic().gradients();
    if (!std::isfinite(actor_sq) || !std::isfinite(critic_sq))
        throw NonFiniteLossError("PPO update " + std::to_string(iterations_ + 1) +
                                 ": non-finite gradient (" +
                                 (std::isfinite(actor_sq) ? "critic" : "actor") + ")");
    const auto scale = [&](double squared) {
        return detail::clip_scale(squared, config_.max_grad_norm);
    };
    const float actor_scale = scale(config_.clip_grad_per_network ? actor_sq
                                                                  : actor_sq + critic_sq);
    const float critic_scale = scale(config_.clip_grad_per_network ? critic_sq
                                                                   : actor_sq + critic_sq);
    const AdamConfig adam{.eps = config_.adam_eps};
    // in bf16 the step also writes each network's bf16 copy, in the same pass over memory
    adam_step(policy_.actor().parameters(), actor_g, actor_adam_, lr, adam, actor_scale,
              team_.get(), policy_.actor().bf16_parameters());
    adam_step(policy_.critic().parameters(), critic_g, critic_adam_, lr, adam, critic_scale,
              team_.get(), policy_.critic().bf16_parameters());

}

template <Environment E>
float Ppo<E>::explained_variance() const {
    // over every rank's rollout: the sums are shared
    return detail::explained_variance(returns_, values_, parallel_.ranks(),
                                      [this](double* sums, std::size_t count) {
                                          if (parallel_.ranks() > 1)
                                              parallel_.reducer->sum(std::span<double>(sums, count));
                                      });
}

// ---- The data-parallel path: more than one shard in all -----------------------------------

// Each minibatch is the union of every shard's part (batch_size samples of its own rollout, in
// the order its own generator shuffled them). Advantages are normalised with the union's mean
// and standard deviation; each shard's gradient is computed alone and the gradients are added
// in shard order (this process's shards one after the other, then the ranks through the
// reducer, in rank order), so K shards in one process and K ranks of one shard compute the same
// bits. The clip and Adam then see the mean of the shards' gradients.
template <Environment E>
void Ppo<E>::update_sharded(IterationStats& stats) {
    const FlushDenormals flush(config_.flush_denormals);
    const int shards = parallel_.shards, total_shards = parallel_.total_shards();
    const int per_shard = config_.n_envs / shards;
    const Eigen::Index n = static_cast<Eigen::Index>(config_.n_steps) * per_shard;
    const float lr = stats.learning_rate;
    const Eigen::Index actor_size = policy_.actor().parameters().size();
    const Eigen::Index critic_size = policy_.critic().parameters().size();
    constexpr Eigen::Index loss_parts = 5;  // policy, value, entropy, approx KL, clipped
    reduce_buffer_.resize(actor_size + critic_size + loss_parts);
    shard_permutations_.resize(static_cast<std::size_t>(shards));
    detail::UpdateTotals totals;
    bool keep_training = true;
    for (int epoch = 0; epoch < config_.n_epochs && keep_training; ++epoch) {
        for (int l = 0; l < shards; ++l) {
            // the shard's samples in its own order (step, then copy), shuffled by its generator
            auto& perm = shard_permutations_[static_cast<std::size_t>(l)];
            perm.resize(static_cast<std::size_t>(n));
            for (Eigen::Index p = 0; p < n; ++p) perm[p] = l * n + p;  // its block
            detail::shuffle_in_place(perm, shard_rng(l));
        }
        double kl_sum = 0;
        long long kl_count = 0;
        for (Eigen::Index start = 0; start < n; start += config_.batch_size) {
            const Eigen::Index size = std::min<Eigen::Index>(config_.batch_size, n - start);
            const auto part = [&](int l) {
                return std::span<const Eigen::Index>(shard_permutations_[l])
                    .subspan(static_cast<std::size_t>(start), static_cast<std::size_t>(size));
            };
            const double union_size = static_cast<double>(size) * total_shards;
            float mean = 0, scale = 1;
            if (config_.normalize_advantage && union_size > 1) {
                double sum = 0;
                for (int l = 0; l < shards; ++l) {
                    double s = 0;
                    for (const Eigen::Index i : part(l)) s += advantages_[i];
                    sum += s;
                }
                const double m = reduced_sum(sum) / union_size;
                double squares = 0;
                for (int l = 0; l < shards; ++l) {
                    double s = 0;
                    for (const Eigen::Index i : part(l)) s += (advantages_[i] - m) * (advantages_[i] - m);
                    squares += s;
                }
                // unbiased standard deviation, as torch.std
                const double sd = std::sqrt(reduced_sum(squares) / (union_size - 1));
                mean = static_cast<float>(m);
                scale = 1.0f / (static_cast<float>(sd) + 1e-8f);
            }
            auto actor_part = reduce_buffer_.segment(0, actor_size);
            auto critic_part = reduce_buffer_.segment(actor_size, critic_size);
            auto loss_part = reduce_buffer_.tail(loss_parts);
            for (int l = 0; l < shards; ++l) {
                gather(part(l));
                if (config_.normalize_advantage && union_size > 1)
                    mb_advantages_.array() = (mb_advantages_.array() - mean) * scale;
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
            const float inv_shards = 1.0f / static_cast<float>(total_shards);
            const float approx_kl = loss_part(3) * inv_shards;
            kl_sum += approx_kl;
            ++kl_count;
            if (config_.target_kl && approx_kl > 1.5f * *config_.target_kl) {
                keep_training = false;  // every rank sees the same sum: all stop here
                break;
            }
            const auto step_start = std::chrono::steady_clock::now();
            policy_.actor().gradients() = actor_part * inv_shards;
            policy_.critic().gradients() = critic_part * inv_shards;
            const auto squared = [](const Vector& g) {
                double s = 0;
                for (Eigen::Index i = 0; i < g.size(); ++i) s += static_cast<double>(g(i)) * g(i);
                return s;
            };
            clip_and_step(lr, squared(policy_.actor().gradients()),
                          squared(policy_.critic().gradients()));
            stats.optimiser_seconds +=
                std::chrono::duration<double>(std::chrono::steady_clock::now() - step_start)
                    .count();
            // the shards' entropies are means over `size` samples each
            totals.add(loss_part(0) * inv_shards, loss_part(1) * inv_shards,
                       static_cast<double>(loss_part(2)) * size, loss_part(4),
                       size * total_shards);
        }
        stats.approx_kl = kl_count ? static_cast<float>(kl_sum / kl_count) : 0.0f;
        if (keep_training) ++stats.epochs_run;
    }
    totals.write(stats);
    stats.explained_variance = explained_variance();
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
