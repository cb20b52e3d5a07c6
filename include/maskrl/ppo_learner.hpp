#pragma once
/// \file
/// The half of Maskable PPO that does not depend on the environment: the actor-critic, its
/// optimisers, the rollout buffer and the observation statistics, the network passes the
/// collection asks for, and the update (advantages, then epochs of minibatches with the clip
/// and Adam, on one shard or several, in one process or several). Ppo<E> owns one and fills
/// its buffer (collector.hpp).
///
/// It is a class template over the networks' scalar type, of which PPO trains `float`, so
/// that its code is compiled only in a file that makes a trainer, and only once per program
/// where src/instances.cpp is linked (MASKRL_EXTERN_TEMPLATES): a user's file then compiles
/// the collection of its own environment and not the update, which is the same for every
/// environment.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "maskrl/adam.hpp"
#include "maskrl/data_parallel.hpp"
#include "maskrl/detail/float_mode.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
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

namespace maskrl {

/// What an observation is given to the networks for, during a collection: each use has a
/// scratch matrix of its own, so that the three may be alive at once.
enum class PolicyInput {
    step,   ///< the copies' current observations (these also update the statistics)
    final,  ///< one copy's final observation after a truncation
    last,   ///< the observations after the rollout's last step
};

/// Policy, optimisers, rollout buffer and update of a Ppo trainer (see the file comment).
template <class T>
class BasicPpoLearner {
    static_assert(std::is_same_v<T, float>, "BasicPpoLearner: PPO trains float networks");

public:
    /// Takes over `policy` and initialises it with `rng` (every rank the same parameters);
    /// `config` is validated by the caller, `parallel` too. Shards 1 and up of this process
    /// get generators of their own from `seed` (data_parallel.hpp, shard_seed).
    BasicPpoLearner(ActorCritic policy, int observation_size, const ActionSpace& space,
                    const PpoConfig& config, DataParallel parallel, std::uint64_t seed, Rng& rng);

    // ---- State --------------------------------------------------------------------------

    /// The policy being trained.
    ActorCritic& policy() { return policy_; }
    const ActorCritic& policy() const { return policy_; }
    /// Adam's states: the actor's, then the critic's.
    std::span<AdamState> optimizers() { return adam_; }
    /// Replaces the policy's parameters by `loaded`'s (the same shapes), keeping its precision.
    void set_parameters(const ActorCritic& loaded);
    /// The running observation statistics (size 0 unless normalize_observations).
    const ObservationNormalizer& observation_normalizer() const { return normalizer_; }
    /// Replaces them; throws std::invalid_argument on another size.
    void set_observation_normalizer(ObservationNormalizer n);
    /// The generators of this process's shards 1 and up.
    std::vector<Rng>& shard_rngs() { return shard_rngs_; }
    /// The generator of shard `shard` of this process: `first` (the trainer's own) for shard 0.
    Rng& shard_rng(int shard, Rng& first) { return shard == 0 ? first : shard_rngs_[shard - 1]; }
    /// How the training is shared among shards and ranks.
    const DataParallel& data_parallel() const { return parallel_; }
    /// The rollout buffer the collection fills (its blocks are the shards).
    RolloutBuffer& rollout() { return rollout_; }

    // ---- What the collection asks of the networks ----------------------------------------

    /// What the networks see of `raw` (observation_size x columns): `raw` itself, or with
    /// normalize_observations its normalised copy, after `raw` has updated the statistics when
    /// `use` is PolicyInput::step. Valid until the next call with the same `use`.
    Eigen::Ref<const Matrix> input(const Eigen::Ref<const Matrix>& raw, PolicyInput use);
    /// The actor's logits for `observations` (actions x columns).
    const Matrix& actor_logits(const Eigen::Ref<const Matrix>& observations) {
        return policy_.actor().forward(observations, actor_ws_);
    }
    /// The distributions the collection draws from and the update recomputes.
    MaskedCategorical& distribution() { return dist_; }
    /// The critic's value of one observation (a column the networks see).
    float bootstrap_value(const Eigen::Ref<const Matrix>& observation);
    /// After the rollout's last step: every copy's value of what follows (from `next`, the
    /// copies' observations as the networks see them), then the values of every stored
    /// observation, in batches of value_batch columns.
    void finish_collection(const Eigen::Ref<const Matrix>& next);
    /// Wall time of the last finish_collection's pass over the stored observations.
    double value_pass_seconds() const { return value_pass_seconds_; }

    // ---- The update ----------------------------------------------------------------------

    /// GAE over the buffer, then n_epochs of minibatch updates at learning rate `lr`, shuffled
    /// by `first` (shard 0's generator) and the other shards' own; `update_name` labels its
    /// errors ("PPO update 12"). Fills `stats`' losses, epochs and timings.
    void update(float lr, Rng& first, const std::string& update_name, IterationStats& stats);
    /// Every rank's episodes, in rank order, each with its copy's index among all ranks
    /// (`copies_per_rank` copies each).
    void share_episodes(std::vector<EpisodeRecord>& episodes, int copies_per_rank);
    /// Compares a checksum of every rank's parameters; a mismatch is a DataParallelError on
    /// every rank, naming update `iteration`.
    void check_parameters(long long iteration);

private:
    static constexpr Eigen::Index value_batch = 512;  // columns per critic pass after collection

    Eigen::Index components() const { return static_cast<Eigen::Index>(space_.components()); }
    void update_one_shard(float lr, Rng& first, const std::string& name, IterationStats& stats);
    void update_sharded(float lr, Rng& first, const std::string& name, IterationStats& stats);
    void gather(std::span<const Eigen::Index> indices);
    MinibatchLoss minibatch_gradients(Eigen::Index size, const std::string& name,
                                      IterationStats& stats);
    void clip_and_step(float lr, double actor_sq, double critic_sq, const std::string& name);
    float explained_variance() const;
    double reduced_sum(double local);

    PpoConfig config_;  // as constructed: what the update reads never changes afterwards
    ActionSpace space_;
    int observation_size_ = 0;
    DataParallel parallel_;
    ActorCritic policy_;
    std::vector<Rng> shard_rngs_;  // shards 1 and up of this process
    std::vector<std::vector<Eigen::Index>> shard_permutations_;  // per shard, rollout indices
    Vector reduce_buffer_;  // actor gradient, critic gradient, minibatch loss parts
    std::unique_ptr<ThreadTeam> team_;  // products and optimiser; size learner_threads
    std::array<AdamState, 2> adam_;     // actor, critic
    double value_pass_seconds_ = 0;

    RolloutBuffer rollout_;
    ObservationNormalizer normalizer_;  // with normalize_observations
    std::array<Matrix, 3> normalized_;  // its outputs, one per PolicyInput

    // minibatch scratch
    std::vector<Eigen::Index> permutation_, mb_indices_;
    Matrix mb_observations_, mb_d_logits_, mb_d_values_;
    MaskMatrix mb_masks_;
    MaskMatrix open_masks_;  // every entry allowed, for naive masking
    Vector mb_advantages_, mb_old_log_probs_, mb_old_values_, mb_returns_;
    Matrix mb_old_component_log_probs_;  // components x minibatch
    std::vector<int> mb_actions_;
    Vector column_scratch_;

    MlpWorkspace actor_ws_, critic_ws_, bootstrap_ws_, value_ws_;
    MaskedCategorical dist_;
};

/// The learner PPO trains.
using PpoLearner = BasicPpoLearner<float>;

template <class T>
BasicPpoLearner<T>::BasicPpoLearner(ActorCritic policy, int observation_size,
                                    const ActionSpace& space, const PpoConfig& config,
                                    DataParallel parallel, std::uint64_t seed, Rng& rng)
    : config_(config),
      space_(space),
      observation_size_(observation_size),
      parallel_(parallel),
      policy_(std::move(policy)),
      team_(std::make_unique<ThreadTeam>(config_.learner_threads)) {
    if (config_.normalize_observations)
        normalizer_ = ObservationNormalizer(observation_size_, config_.observation_clip);
    policy_.init(rng);
    for (int l = 1; l < parallel_.shards; ++l)
        shard_rngs_.emplace_back(shard_seed(seed, parallel_.first_shard() + l));
    policy_.actor().set_precision(config_.precision);
    policy_.critic().set_precision(config_.precision);
    for (MlpWorkspace* ws : {&actor_ws_, &critic_ws_, &bootstrap_ws_, &value_ws_})
        ws->team = team_.get();
    adam_[0].reset(policy_.actor().parameters().size());
    adam_[1].reset(policy_.critic().parameters().size());
    rollout_.resize(observation_size_, space_, config_.n_steps, config_.n_envs, parallel_.shards,
                    config_.per_component_ratio);
    permutation_.resize(static_cast<std::size_t>(rollout_.size()));
    column_scratch_ = Vector::Zero(space_.size());
}

template <class T>
void BasicPpoLearner<T>::set_parameters(const ActorCritic& loaded) {
    detail::require_same_networks(loaded, policy_, "Ppo::set_parameters");
    policy_.actor().parameters() = loaded.actor().parameters();
    policy_.critic().parameters() = loaded.critic().parameters();
    policy_.actor().refresh_bf16();
    policy_.critic().refresh_bf16();
}

template <class T>
void BasicPpoLearner<T>::set_observation_normalizer(ObservationNormalizer n) {
    if (n.size() != normalizer_.size())
        throw std::invalid_argument("Ppo::set_observation_normalizer: statistics of " +
                                    std::to_string(n.size()) + " values, the trainer has " +
                                    std::to_string(normalizer_.size()));
    if (n.clip() != normalizer_.clip())
        throw std::invalid_argument("Ppo::set_observation_normalizer: statistics clipped at " +
                                    std::to_string(n.clip()) + ", the trainer clips at " +
                                    std::to_string(normalizer_.clip()) +
                                    " (PpoConfig::observation_clip)");
    normalizer_ = std::move(n);
}

// ---- The collection's network passes ---------------------------------------------------

// (`raw` is always a block of a matrix, which a Ref binds without a copy, so returning it is
// safe.)
template <class T>
Eigen::Ref<const Matrix> BasicPpoLearner<T>::input(const Eigen::Ref<const Matrix>& raw,
                                                   PolicyInput use) {
    if (!config_.normalize_observations) return raw;
    if (use == PolicyInput::step) normalizer_.update(raw);
    Matrix& scratch = normalized_[static_cast<std::size_t>(use)];
    normalizer_.normalize(raw, scratch);
    return scratch;
}

template <class T>
float BasicPpoLearner<T>::bootstrap_value(const Eigen::Ref<const Matrix>& observation) {
    const FlushDenormals flush(config_.flush_denormals);  // as for every other value
    return policy_.critic().forward(observation, bootstrap_ws_)(0, 0);
}

// The values do not steer the collection, so the critic runs once over the whole rollout in
// large batches (a matrix product) instead of once per step (a matrix-vector product that
// reads every weight for one column).
template <class T>
void BasicPpoLearner<T>::finish_collection(const Eigen::Ref<const Matrix>& next) {
    const FlushDenormals flush(config_.flush_denormals);
    const int per_shard = rollout_.copies_per_block();
    for (int l = 0; l < parallel_.shards; ++l) {
        const Matrix& last =
            policy_.critic().forward(next.middleCols(l * per_shard, per_shard), critic_ws_);
        for (int e = 0; e < per_shard; ++e) rollout_.last_values[l * per_shard + e] = last(0, e);
    }
    const Eigen::Index n = rollout_.block_size();
    const auto value_pass_start = std::chrono::steady_clock::now();
    for (int l = 0; l < parallel_.shards; ++l)
        for (Eigen::Index start = l * n; start < (l + 1) * n; start += value_batch) {
            const Eigen::Index size = std::min(value_batch, (l + 1) * n - start);
            const Matrix& values =
                policy_.critic().forward(rollout_.observations.middleCols(start, size), value_ws_);
            for (Eigen::Index i = 0; i < size; ++i) rollout_.values[start + i] = values(0, i);
        }
    value_pass_seconds_ = detail::seconds_since(value_pass_start);
}

// ---- The update --------------------------------------------------------------------------

// The update is detail::run_update's loop; what differs between one shard and several is how
// a minibatch's gradient is computed and reduced, which the two functions below pass in.
template <class T>
void BasicPpoLearner<T>::update(float lr, Rng& first, const std::string& update_name,
                                IterationStats& stats) {
    rollout_.compute_advantages(config_.gamma, config_.gae_lambda);
    stats.learning_rate = lr;
    const FlushDenormals flush(config_.flush_denormals);
    if (parallel_.total_shards() > 1)
        update_sharded(lr, first, update_name, stats);
    else
        update_one_shard(lr, first, update_name, stats);
    stats.explained_variance = explained_variance();
}

// One shard: the minibatch is batch_size samples of the rollout, shuffled by the trainer's
// generator (the order carries over from epoch to epoch, as sb3's does); the gradient norm for
// the clip comes from the backward pass (each block's norm taken while it was in cache), and
// the clip's scale is applied inside the Adam pass, so the gradients are read only once more.
template <class T>
void BasicPpoLearner<T>::update_one_shard(float lr, Rng& first, const std::string& name,
                                          IterationStats& stats) {
    for (std::size_t i = 0; i < permutation_.size(); ++i)
        permutation_[i] = static_cast<Eigen::Index>(i);
    const auto gradients = [&](Eigen::Index start, Eigen::Index size) {
        gather(std::span<const Eigen::Index>(permutation_).subspan(
            static_cast<std::size_t>(start), static_cast<std::size_t>(size)));
        if (config_.normalize_advantage && size > 1) detail::normalize_advantages(mb_advantages_);
        const MinibatchLoss r = minibatch_gradients(size, name, stats);
        // the entropy sum in float, as this path always took it
        return detail::MinibatchOutcome{r.policy_loss, r.value_loss,
                                        r.entropy * static_cast<float>(size), r.approx_kl,
                                        static_cast<double>(r.clipped), size};
    };
    const auto step = [&] {
        const auto step_start = std::chrono::steady_clock::now();
        clip_and_step(lr, policy_.actor().gradient_squared_norm(actor_ws_),
                      policy_.critic().gradient_squared_norm(critic_ws_), name);
        stats.optimiser_seconds += detail::seconds_since(step_start);
    };
    detail::run_update(
        config_, rollout_.size(), config_.batch_size,
        [&] { detail::shuffle_in_place(permutation_, first); }, gradients, step, stats);
}

// Several shards (in this process, in other ranks, or both). Each minibatch is the union of
// every shard's part (batch_size samples of its own rollout block, in the order its own
// generator shuffled them). Advantages are normalised with the union's mean and standard
// deviation; each shard's gradient is computed alone and the gradients are added in shard
// order (this process's shards one after the other, then the ranks through the reducer, in
// rank order), so K shards in one process and K ranks of one shard compute the same bits. The
// clip and Adam then see the mean of the shards' gradients.
template <class T>
void BasicPpoLearner<T>::update_sharded(float lr, Rng& first, const std::string& name,
                                        IterationStats& stats) {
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
            detail::shuffle_in_place(perm, shard_rng(l, first));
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
            const MinibatchLoss r = minibatch_gradients(size, name, stats);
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
        clip_and_step(lr, detail::serial_squared_norm(policy_.actor().gradients()),
                      detail::serial_squared_norm(policy_.critic().gradients()), name);
        stats.optimiser_seconds += detail::seconds_since(step_start);
    };
    detail::run_update(config_, n, config_.batch_size, shuffle, gradients, step, stats);
}

template <class T>
void BasicPpoLearner<T>::gather(std::span<const Eigen::Index> indices) {
    const auto size = static_cast<Eigen::Index>(indices.size());
    if (mb_observations_.cols() != size) {
        mb_observations_.resize(observation_size_, size);
        mb_masks_.resize(space_.size(), size);
        mb_d_logits_.resize(space_.size(), size);
        mb_d_values_.resize(1, size);
        mb_advantages_.resize(size);
        mb_old_log_probs_.resize(size);
        if (rollout_.keeps_component_log_probs())
            mb_old_component_log_probs_.resize(components(), size);
        mb_old_values_.resize(size);
        mb_returns_.resize(size);
        mb_actions_.resize(static_cast<std::size_t>(size * components()));
    }
    mb_indices_.resize(static_cast<std::size_t>(size));
    for (Eigen::Index b = 0; b < size; ++b) {
        const Eigen::Index i = indices[static_cast<std::size_t>(b)];
        mb_indices_[static_cast<std::size_t>(b)] = i;
        mb_observations_.col(b) = rollout_.observations.col(i);
        mb_masks_.col(b) = rollout_.masks.col(i);
        mb_advantages_(b) = rollout_.advantages[static_cast<std::size_t>(i)];
    }
}

// A minibatch's forward pass, loss and backward pass (gradients overwritten).
template <class T>
MinibatchLoss BasicPpoLearner<T>::minibatch_gradients(Eigen::Index size, const std::string& name,
                                                      IterationStats& stats) {
    const auto forward_start = std::chrono::steady_clock::now();
    const Matrix& logits = policy_.actor().forward(mb_observations_, actor_ws_);
    const Matrix& values = policy_.critic().forward(mb_observations_, critic_ws_);
    stats.products_seconds += detail::seconds_since(forward_start);
    // Where masking enters the update: the stored masks are applied again to the recomputed
    // log-probabilities and entropy; naive masking (its other place, in the collection) leaves
    // them out.
    if (config_.naive_masking) {
        if (open_masks_.cols() != size) open_masks_.setConstant(space_.size(), size, true);
        dist_.compute(logits, open_masks_, space_.nvec);
    } else {
        dist_.compute(logits, mb_masks_, space_.nvec);
    }
    const Eigen::Index k = components();
    for (Eigen::Index b = 0; b < size; ++b) {
        const auto i = static_cast<std::size_t>(mb_indices_[static_cast<std::size_t>(b)]);
        std::copy_n(rollout_.actions.begin() + static_cast<std::ptrdiff_t>(i) * k, k,
                    mb_actions_.begin() + b * k);
        mb_old_log_probs_(b) = rollout_.log_probs[i];
        rollout_.copy_component_log_probs(i, mb_old_component_log_probs_, b);
        mb_old_values_(b) = rollout_.values[i];
        mb_returns_(b) = rollout_.returns[i];
    }
    const MinibatchLoss r = ppo_loss(dist_, values, mb_actions_, mb_old_log_probs_,
                                     mb_old_component_log_probs_, mb_advantages_, mb_returns_,
                                     mb_old_values_, config_,
                                     mb_d_logits_, mb_d_values_, column_scratch_);
    detail::check_finite(r, name);
    const auto backward_start = std::chrono::steady_clock::now();
    policy_.actor().backward(mb_d_logits_, actor_ws_, GradientMode::overwrite);
    policy_.critic().backward(mb_d_values_, critic_ws_, GradientMode::overwrite);
    stats.products_seconds += detail::seconds_since(backward_start);
    return r;
}

// The clip (from the two squared norms) and both Adam steps; in bf16 a step also writes its
// network's bf16 copy, in the same pass over memory.
template <class T>
void BasicPpoLearner<T>::clip_and_step(float lr, double actor_sq, double critic_sq,
                                       const std::string& name) {
    const detail::ClipScales scales = detail::clip_scales(config_, actor_sq, critic_sq, name);
    const AdamConfig adam{.eps = config_.adam_eps};
    adam_step(policy_.actor().parameters(), policy_.actor().gradients(), adam_[0], lr, adam,
              scales.actor, team_.get(), policy_.actor().bf16_parameters());
    adam_step(policy_.critic().parameters(), policy_.critic().gradients(), adam_[1], lr, adam,
              scales.critic, team_.get(), policy_.critic().bf16_parameters());
}

template <class T>
float BasicPpoLearner<T>::explained_variance() const {
    // over every rank's rollout: the sums are shared
    return detail::explained_variance(rollout_.returns, rollout_.values, parallel_.ranks(),
                                      [this](double* sums, std::size_t count) {
                                          if (parallel_.ranks() > 1)
                                              parallel_.reducer->sum(std::span<double>(sums, count));
                                      });
}

// This process's part of a sum (its shards' parts already added in order), added to the other
// ranks' parts in rank order.
template <class T>
double BasicPpoLearner<T>::reduced_sum(double local) {
    if (parallel_.ranks() > 1) parallel_.reducer->sum(std::span<double>(&local, 1));
    return local;
}

template <class T>
void BasicPpoLearner<T>::share_episodes(std::vector<EpisodeRecord>& episodes,
                                        int copies_per_rank) {
    static_assert(std::is_trivially_copyable_v<EpisodeRecord>);
    for (auto& e : episodes) e.env_index += parallel_.rank() * copies_per_rank;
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

template <class T>
void BasicPpoLearner<T>::check_parameters(long long iteration) {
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
        throw DataParallelError("PPO update " + std::to_string(iteration) +
                                ": the ranks' parameters differ (checksums: " + listing + ")");
}

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that makes a Ppo trainer.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template class BasicPpoLearner<float>;
#endif

}  // namespace maskrl
