#pragma once
/// \file
/// Recurrent Maskable PPO: PPO with invalid-action masking whose actor and critic may each carry
/// a GRU state from step to step (sb3-contrib's RecurrentPPO gives the semantics, with masks).
///
/// Collection carries every copy's state across steps and across iterations, zeroes it where
/// an episode starts, and stores each step's mask, its episode-start flag, and the state at
/// the start of every training sequence. The update cuts each copy's n_steps into sequences of
/// sequence_length steps (the last one padded when n_steps is not a multiple), runs the
/// networks over whole sequences from their stored start states (restarting at the episode
/// starts inside them), re-applies the stored masks, and backpropagates through time within
/// each sequence. A truncated episode still bootstraps from its final observation's value,
/// computed from the critic's state at that step.
///
/// Everything else is Ppo's: GAE, the clipped loss (ppo_loss), advantage normalisation per
/// minibatch, the global gradient-norm clip, Adam, target_kl, the linear schedule.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "maskrl/adam.hpp"
#include "maskrl/collector.hpp"
#include "maskrl/data_parallel.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/detail/float_mode.hpp"
#include "maskrl/gae.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/random.hpp"
#include "maskrl/recurrent_policy.hpp"
#include "maskrl/rollout_buffer.hpp"
#include "maskrl/training_memory.hpp"
#include "maskrl/vec_env.hpp"

namespace maskrl {

/// Recurrent Maskable PPO on copies of environment `E`.
template <Environment E>
class RecurrentPpo : public PpoTrainerBase<E> {
    using Base = PpoTrainerBase<E>;
    // the base's members, found without this-> (the base depends on E)
    using Base::components, Base::config_, Base::envs_, Base::iterations_, Base::rng_,
        Base::total_steps_;

  public:
    /// Trains on `config.n_envs` copies of `prototype`; `seed` fixes initialisation, episode
    /// seeds, sampling and the sequences' order. An epoch takes as many minibatches as Ppo's
    /// (rollout / batch_size, rounded up), each of whole sequences, as many in each as the
    /// sequences allow (so padding does not add a minibatch). Precision::bf16, several learner
    /// threads and data parallelism are Ppo's only (refused here).
    RecurrentPpo(const E& prototype, PpoConfig config, RecurrentConfig recurrent,
                 std::uint64_t seed);

    /// One iteration: collect, advantages, update.
    IterationStats iterate();
    /// Phase 1 alone: fills the rollout with n_steps transitions from every copy.
    void collect_rollout();
    /// Phases 2 and 3 alone on the current rollout.
    void update_policy(IterationStats& stats);

    // (and PpoTrainerBase's settings and state)
    using Base::action_space, Base::observation_size, Base::rollout_size;
    const RecurrentConfig& recurrent_config() const { return recurrent_; }

    /// Steps collected per iteration (what total_steps() advances by).
    long long steps_per_iteration() const { return rollout_size(); }
    /// Resets every copy and forgets every copy's memory (e.g. at a curriculum stage's start).
    void reset_copies() {
        envs_.reset();
        for (int e = 0; e < config_.n_envs; ++e) state_.reset(e);
        std::fill(next_starts_.begin(), next_starts_.end(), 1);
    }

    RecurrentActorCritic& policy() { return policy_; }
    const RecurrentActorCritic& policy() const { return policy_; }
    /// The copies' current memory (what the next collection starts from; a copy whose next
    /// step starts an episode is zeroed when that step is taken).
    const RecurrentState& state() const { return state_; }
    /// Adam's states, one per parameter block, named by optimizer_names: the actor's GRU, the
    /// actor's head, the critic's GRU, the critic's head (a network without a GRU has an empty
    /// one). A checkpoint stores part p as section "adam." + optimizer_names[p].
    std::span<AdamState> optimizers() { return adam_; }
    static constexpr std::array<std::string_view, 4> optimizer_names = {
        "actor.gru", "actor", "critic.gru", "critic"};
    /// optimizers()[part], checked: std::out_of_range outside 0 to 3.
    AdamState& optimizer(int part) {
        if (part < 0 || part > 3)
            throw std::out_of_range("RecurrentPpo::optimizer: part " + std::to_string(part) +
                                    ", expected 0 to 3");
        return adam_[static_cast<std::size_t>(part)];
    }
    /// Replaces the policy by `loaded`; throws std::invalid_argument unless its networks have
    /// the trainer's shapes and it acts in the trainer's action space (the workspaces and
    /// Adam's moments are sized for them).
    void set_parameters(RecurrentActorCritic loaded) {
        detail::require_same_networks(loaded, policy_, "RecurrentPpo::set_parameters");
        policy_ = std::move(loaded);
    }
    /// Recurrent training runs in one process, one shard (for code written for both trainers).
    const DataParallel& data_parallel() const { return parallel_; }
    /// No other shards: always empty (for code written for both trainers).
    std::vector<Rng>& shard_rngs() { return no_shards_; }

    /// Sequences per copy per rollout, and per minibatch.
    int sequences_per_copy() const {
        return (config_.n_steps + recurrent_.sequence_length - 1) / recurrent_.sequence_length;
    }
    int sequences_per_minibatch() const {
        const long long minibatches =
            (rollout_size() + config_.batch_size - 1) / config_.batch_size;
        const long long sequences = static_cast<long long>(config_.n_envs) * sequences_per_copy();
        return static_cast<int>((sequences + minibatches - 1) / minibatches);
    }

    /// The last rollout, step-major (index t * n_envs + e), for tests and custom loops.
    struct RolloutView {
        const Matrix& observations;  ///< observation_size x rollout
        const MaskMatrix& masks;     ///< the masks the actions were drawn under
        std::span<const int> actions;
        std::span<const std::uint8_t> episode_starts;  ///< 1: the step begins an episode
        std::span<const StepEnd> ends;
        std::span<const float> values, bootstrap_values, rewards;
    };
    RolloutView rollout() const {
        return {rollout_.observations, rollout_.masks,  rollout_.actions,
                starts_,               rollout_.ends,   rollout_.values,
                rollout_.bootstrap_values, rollout_.rewards};
    }

  private:
    Eigen::Index index(int t, int e) const { return rollout_.slot(t, e); }
    void collect_steps();
    void sample_actions(const Matrix& logits, int t);
    void update(IterationStats& stats);
    Eigen::Index gather(std::span<const Eigen::Index> sequences);
    void clip_and_step(float lr, double actor_sq, double critic_sq);
    float explained_variance() const;
    std::string update_name() const {
        return "recurrent PPO update " + std::to_string(iterations_ + 1);
    }

    RecurrentConfig recurrent_;
    RecurrentActorCritic policy_;
    std::array<AdamState, 4> adam_;  // optimizer_names' order
    DataParallel parallel_;
    std::vector<Rng> no_shards_;

    // memory carried across steps and iterations
    RecurrentState state_;
    std::vector<std::uint8_t> next_starts_;  // per copy: its next step begins an episode

    // the rollout (one block, step-major: index(t, e) = t * n_envs + e), each step's
    // episode-start flag, and the state at the first step of sequence s of copy e (column
    // e * sequences_per_copy() + s)
    RolloutBuffer rollout_;
    std::vector<std::uint8_t> starts_;
    Matrix sequence_actor_, sequence_critic_;

    // collection scratch
    std::vector<int> step_actions_;
    std::vector<std::uint8_t> zeros_;
    RecurrentWorkspace actor_ws_, critic_ws_, bootstrap_ws_;
    MaskedCategorical dist_;

    // minibatch scratch: columns t * S + b (S sequences), the valid ones listed in mb_valid_
    std::vector<Eigen::Index> order_;
    Matrix mb_observations_, mb_actor_initial_, mb_critic_initial_;
    MaskMatrix mb_masks_;
    std::vector<std::uint8_t> mb_starts_;
    std::vector<Eigen::Index> mb_valid_;  // minibatch column -> rollout index, valid ones only
    std::vector<Eigen::Index> mb_columns_;  // the valid columns' positions in the minibatch
    Matrix mb_logits_, mb_values_, mb_d_logits_, mb_d_values_, d_logits_full_, d_values_full_;
    MaskMatrix mb_valid_masks_;
    Vector mb_advantages_, mb_old_log_probs_, mb_old_values_, mb_returns_, column_scratch_;
    Matrix mb_old_component_log_probs_;  // components x minibatch
    std::vector<int> mb_actions_;
};

template <Environment E>
RecurrentPpo<E>::RecurrentPpo(const E& prototype, PpoConfig config, RecurrentConfig recurrent,
                              std::uint64_t seed)
    : Base(prototype,
           (config.validate(), recurrent.validate(),
            check_training_memory(
                estimate_recurrent_training_memory(
                    observation_size_of(prototype), action_space_of(prototype), config,
                    {.hidden = recurrent.hidden,
                     .networks = int{recurrent.actor_recurrent} + int{recurrent.critic_recurrent},
                     .sequence_length = recurrent.sequence_length},
                    sizeof(E)),
                config),
            std::move(config)),
           seed),
      recurrent_(recurrent),
      policy_(envs_.observation_size(), envs_.action_space(), config_.network, recurrent_) {
    if (config_.precision != Precision::fp32)
        throw std::invalid_argument("RecurrentPpo: precision bf16 is not supported for recurrent "
                                    "policies; use fp32");
    if (config_.naive_masking || config_.normalize_observations)
        throw std::invalid_argument(std::string("RecurrentPpo: ") +
                                    (config_.naive_masking ? "naive_masking"
                                                           : "normalize_observations") +
                                    " is not supported for recurrent policies (Ppo has it); "
                                    "expected false");
    if (config_.learner_threads != 1)
        throw std::invalid_argument("RecurrentPpo: learner_threads " +
                                    std::to_string(config_.learner_threads) +
                                    ", recurrent training runs on one thread (expected 1)");
    policy_.init(rng_);
    auto reset_adam = [](AdamState& s, const Vector& p) { s.reset(p.size()); };
    reset_adam(adam_[0], policy_.actor().gru().parameters());
    reset_adam(adam_[1], policy_.actor().head().parameters());
    reset_adam(adam_[2], policy_.critic().gru().parameters());
    reset_adam(adam_[3], policy_.critic().head().parameters());
    const Eigen::Index n = rollout_size(), k = components();
    const int copies = config_.n_envs;
    state_ = policy_.initial_state(copies);
    next_starts_.assign(static_cast<std::size_t>(copies), 1);
    rollout_.resize(observation_size(), action_space(), config_.n_steps, copies, 1,
                    config_.per_component_ratio);
    starts_.assign(static_cast<std::size_t>(n), 0);
    const Eigen::Index sequences = static_cast<Eigen::Index>(copies) * sequences_per_copy();
    sequence_actor_.setZero(policy_.actor().state_size(), sequences);
    sequence_critic_.setZero(policy_.critic().state_size(), sequences);
    step_actions_.assign(static_cast<std::size_t>(copies * k), 0);
    zeros_.assign(static_cast<std::size_t>(copies), 0);
    order_.resize(static_cast<std::size_t>(sequences));
    column_scratch_ = Vector::Zero(action_space().size());
    envs_.reset();
}

template <Environment E>
IterationStats RecurrentPpo<E>::iterate() {
    IterationStats stats = detail::timed_iteration([this] { collect_rollout(); },
                                                   [this](IterationStats& s) { update_policy(s); });
    ++iterations_;
    stats.total_steps = total_steps_;
    stats.episodes = envs_.take_finished_episodes();
    return stats;
}

// As Ppo's: an exception while collecting discards the rollout, and every copy (with its
// memory) starts afresh at the next collection.
template <Environment E>
void RecurrentPpo<E>::collect_rollout() {
    Base::collect_or_discard([this] { reset_copies(); }, [this] { collect_steps(); });
}

// The collection (collector.hpp) with the memory carried through it: a copy's state is zeroed
// where its episode starts, the states each training sequence starts from are kept, and the
// critic's value of each step is computed with the state it has then. The whole collection
// runs with denormals flushed, the environment's steps included.
template <Environment E>
void RecurrentPpo<E>::collect_steps() {
    const int n_envs = config_.n_envs, length = recurrent_.sequence_length;
    const FlushDenormals flush(config_.flush_denormals);
    RecurrentNet& actor = policy_.actor();
    RecurrentNet& critic = policy_.critic();
    auto hooks = detail::step_hooks(
        /* observe */ [this](int) { return Eigen::Ref<const Matrix>(envs_.observations()); },
        /* act */
        [&](const Eigen::Ref<const Matrix>& obs, int t, std::vector<int>&) {
            for (int e = 0; e < n_envs; ++e) {
                if (next_starts_[e]) state_.reset(e);
                starts_[index(t, e)] = next_starts_[e];
            }
            if (t % length == 0) {  // a sequence begins: keep the states it starts from
                for (int e = 0; e < n_envs; ++e) {
                    const Eigen::Index s =
                        static_cast<Eigen::Index>(e) * sequences_per_copy() + t / length;
                    if (actor.recurrent()) sequence_actor_.col(s) = state_.actor.col(e);
                    if (critic.recurrent()) sequence_critic_.col(s) = state_.critic.col(e);
                }
            }
            const Matrix& logits = actor.forward(obs, zeros_, state_.actor, actor_ws_);
            sample_actions(logits, t);
            if (actor.recurrent()) state_.actor = actor.states(actor_ws_);
            const Matrix& values = critic.forward(obs, zeros_, state_.critic, critic_ws_);
            for (int e = 0; e < n_envs; ++e) rollout_.values[index(t, e)] = values(0, e);
            if (critic.recurrent()) state_.critic = critic.states(critic_ws_);
        },
        /* bootstrap */
        [&](int e) {
            // the final observation is read with the state its episode reached
            const std::uint8_t no_start = 0;
            const Matrix initial =
                critic.recurrent() ? Matrix(state_.critic.col(e)) : Matrix(0, 1);
            return critic.forward(envs_.final_observations().col(e), {&no_start, 1},
                                  initial, bootstrap_ws_)(0, 0);
        },
        /* stepped */ [this](int e, StepEnd end) { next_starts_[e] = end != StepEnd::none; });
    detail::collect_steps(envs_, rollout_, hooks, config_, step_actions_, total_steps_, n_envs,
                          update_name());
    // the value of what follows the rollout, from the state the next collection starts with
    // (zero where an episode starts: the flags restart those columns)
    const Matrix& last = critic.forward(envs_.observations(), next_starts_, state_.critic,
                                        bootstrap_ws_);
    for (int e = 0; e < n_envs; ++e) rollout_.last_values[e] = last(0, e);
}

// Every copy's action for the current step from `logits`, with the trainer's generator in copy
// order (detail::draw_actions, as Ppo draws), and its log-probability.
template <Environment E>
void RecurrentPpo<E>::sample_actions(const Matrix& logits, int t) {
    const int m = config_.n_envs;
    const auto k = static_cast<std::size_t>(components());
    detail::draw_actions(envs_, dist_, logits, 0, m, step_actions_, rng_);
    for (int b = 0; b < m; ++b) {
        const std::span<const int> chosen = std::span<const int>(step_actions_).subspan(b * k, k);
        const auto slot = static_cast<std::size_t>(index(t, b));
        rollout_.record_log_probs(slot, dist_, b, chosen);
    }
}

// ---- Phases 2 and 3 ------------------------------------------------------------------------

template <Environment E>
void RecurrentPpo<E>::update_policy(IterationStats& stats) {
    rollout_.compute_advantages(config_.gamma, config_.gae_lambda);
    stats.learning_rate = this->current_learning_rate();
    update(stats);
}

// Lays out the minibatch of `sequences` (each copy e's sequence s numbered
// e * sequences_per_copy() + s) time-major: column t * S + b is step t of sequence b. Steps past
// the rollout's end are padding: zero observation, every action allowed, a restart, and no part
// in the loss. Returns the number of valid columns.
template <Environment E>
Eigen::Index RecurrentPpo<E>::gather(std::span<const Eigen::Index> sequences) {
    const auto count = static_cast<Eigen::Index>(sequences.size());
    const int length = recurrent_.sequence_length, per_copy = sequences_per_copy();
    const Eigen::Index columns = count * length;
    mb_observations_.resize(observation_size(), columns);
    mb_masks_.resize(action_space().size(), columns);
    mb_starts_.assign(static_cast<std::size_t>(columns), 0);
    mb_actor_initial_.resize(policy_.actor().state_size(), count);
    mb_critic_initial_.resize(policy_.critic().state_size(), count);
    mb_valid_.clear();
    mb_columns_.clear();
    for (Eigen::Index b = 0; b < count; ++b) {
        const Eigen::Index q = sequences[static_cast<std::size_t>(b)];
        const int e = static_cast<int>(q / per_copy), s = static_cast<int>(q % per_copy);
        if (policy_.actor().recurrent()) mb_actor_initial_.col(b) = sequence_actor_.col(q);
        if (policy_.critic().recurrent()) mb_critic_initial_.col(b) = sequence_critic_.col(q);
        for (int tau = 0; tau < length; ++tau) {
            const int t = s * length + tau;
            const Eigen::Index c = static_cast<Eigen::Index>(tau) * count + b;
            if (t < config_.n_steps) {
                const Eigen::Index i = index(t, e);
                mb_observations_.col(c) = rollout_.observations.col(i);
                mb_masks_.col(c) = rollout_.masks.col(i);
                mb_starts_[static_cast<std::size_t>(c)] = starts_[static_cast<std::size_t>(i)];
            } else {
                mb_observations_.col(c).setZero();
                mb_masks_.col(c).setConstant(true);
                mb_starts_[static_cast<std::size_t>(c)] = 1;
            }
        }
    }
    // the valid columns in column order, and their rollout indices
    for (Eigen::Index c = 0; c < columns; ++c) {
        const Eigen::Index b = c % count, tau = c / count;
        const Eigen::Index q = sequences[static_cast<std::size_t>(b)];
        const int t = static_cast<int>((q % per_copy) * length + tau);
        if (t >= config_.n_steps) continue;
        mb_columns_.push_back(c);
        mb_valid_.push_back(index(t, static_cast<int>(q / per_copy)));
    }
    const auto valid = static_cast<Eigen::Index>(mb_valid_.size());
    const Eigen::Index k = components();
    mb_logits_.resize(action_space().size(), valid);
    mb_values_.resize(1, valid);
    mb_d_logits_.resize(action_space().size(), valid);
    mb_d_values_.resize(1, valid);
    mb_valid_masks_.resize(action_space().size(), valid);
    mb_advantages_.resize(valid);
    mb_old_log_probs_.resize(valid);
    if (rollout_.keeps_component_log_probs()) mb_old_component_log_probs_.resize(k, valid);
    mb_old_values_.resize(valid);
    mb_returns_.resize(valid);
    mb_actions_.resize(static_cast<std::size_t>(valid * k));
    for (Eigen::Index j = 0; j < valid; ++j) {
        const auto i = static_cast<std::size_t>(mb_valid_[static_cast<std::size_t>(j)]);
        mb_valid_masks_.col(j) = rollout_.masks.col(static_cast<Eigen::Index>(i));
        mb_advantages_(j) = rollout_.advantages[i];
        mb_old_log_probs_(j) = rollout_.log_probs[i];
        rollout_.copy_component_log_probs(i, mb_old_component_log_probs_, j);
        mb_old_values_(j) = rollout_.values[i];
        mb_returns_(j) = rollout_.returns[i];
        std::copy_n(rollout_.actions.begin() + static_cast<std::ptrdiff_t>(i * k), k,
                    mb_actions_.begin() + j * k);
    }
    return valid;
}

// detail::run_update's loop over minibatches of whole sequences: the loss from the valid
// columns, then (unless target_kl stops the update) backpropagation through time over the
// whole minibatch, the padding's gradient zero.
template <Environment E>
void RecurrentPpo<E>::update(IterationStats& stats) {
    const FlushDenormals flush(config_.flush_denormals);
    RecurrentNet& actor = policy_.actor();
    RecurrentNet& critic = policy_.critic();
    const auto sequences = static_cast<Eigen::Index>(order_.size());
    for (Eigen::Index q = 0; q < sequences; ++q) order_[static_cast<std::size_t>(q)] = q;
    Eigen::Index valid = 0;
    const auto gradients = [&](Eigen::Index start, Eigen::Index count) {
        valid = gather(std::span<const Eigen::Index>(order_).subspan(
            static_cast<std::size_t>(start), static_cast<std::size_t>(count)));
        if (config_.normalize_advantage && valid > 1) detail::normalize_advantages(mb_advantages_);
        const auto forward_start = std::chrono::steady_clock::now();
        const Matrix& logits =
            actor.forward(mb_observations_, mb_starts_, mb_actor_initial_, actor_ws_);
        const Matrix& values =
            critic.forward(mb_observations_, mb_starts_, mb_critic_initial_, critic_ws_);
        stats.products_seconds += detail::seconds_since(forward_start);
        for (Eigen::Index j = 0; j < valid; ++j) {
            const Eigen::Index c = mb_columns_[static_cast<std::size_t>(j)];
            mb_logits_.col(j) = logits.col(c);
            mb_values_(0, j) = values(0, c);
        }
        dist_.compute(mb_logits_, mb_valid_masks_, action_space().nvec);
        const MinibatchLoss r = ppo_loss(dist_, mb_values_, mb_actions_, mb_old_log_probs_,
                                         mb_old_component_log_probs_, mb_advantages_,
                                         mb_returns_, mb_old_values_, config_,
                                         mb_d_logits_, mb_d_values_, column_scratch_);
        detail::check_finite(r, update_name());
        return detail::MinibatchOutcome{r.policy_loss, r.value_loss,
                                        r.entropy * static_cast<double>(valid), r.approx_kl,
                                        static_cast<double>(r.clipped), valid};
    };
    const auto step = [&] {
        d_logits_full_.setZero(action_space().size(), mb_observations_.cols());
        d_values_full_.setZero(1, mb_observations_.cols());
        for (Eigen::Index j = 0; j < valid; ++j) {
            const Eigen::Index c = mb_columns_[static_cast<std::size_t>(j)];
            d_logits_full_.col(c) = mb_d_logits_.col(j);
            d_values_full_(0, c) = mb_d_values_(0, j);
        }
        const auto backward_start = std::chrono::steady_clock::now();
        const double actor_sq =
            actor.backward(d_logits_full_, mb_starts_, mb_observations_, actor_ws_);
        const double critic_sq =
            critic.backward(d_values_full_, mb_starts_, mb_observations_, critic_ws_);
        stats.products_seconds += detail::seconds_since(backward_start);
        const auto step_start = std::chrono::steady_clock::now();
        clip_and_step(stats.learning_rate, actor_sq, critic_sq);
        stats.optimiser_seconds += detail::seconds_since(step_start);
    };
    detail::run_update(
        config_, sequences, sequences_per_minibatch(),
        [&] { detail::shuffle_in_place(order_, rng_); }, gradients, step, stats);
    stats.explained_variance = explained_variance();
}

// The clip over both networks' squared norms, then an Adam step for each of the four parts.
template <Environment E>
void RecurrentPpo<E>::clip_and_step(float lr, double actor_sq, double critic_sq) {
    const detail::ClipScales scales = detail::clip_scales(config_, actor_sq, critic_sq,
                                                          update_name());
    const AdamConfig adam{.eps = config_.adam_eps};
    const auto step = [&](auto& layer, AdamState& state, float s) {
        if (layer.parameters().size() > 0)
            adam_step(layer.parameters(), layer.gradients(), state, lr, adam, s);
    };
    step(policy_.actor().gru(), adam_[0], scales.actor);
    step(policy_.actor().head(), adam_[1], scales.actor);
    step(policy_.critic().gru(), adam_[2], scales.critic);
    step(policy_.critic().head(), adam_[3], scales.critic);
}

template <Environment E>
float RecurrentPpo<E>::explained_variance() const {
    return detail::explained_variance(rollout_.returns, rollout_.values, 1, [](double*, std::size_t) {});
}

}  // namespace maskrl
