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
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/adam.hpp"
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

/// Maskable PPO on copies of environment `E`.
template <Environment E>
class Ppo {
public:
    /// Trains on `config.n_envs` copies of `prototype`; `seed` fixes initialisation, episode
    /// seeds, action sampling and minibatch order.
    Ppo(const E& prototype, PpoConfig config, std::uint64_t seed);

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

    /// Steps collected per iteration (all copies).
    long long rollout_size() const {
        return static_cast<long long>(config_.n_steps) * config_.n_envs;
    }
    /// Learning rate at the current step count (the update uses it after collecting, at the
    /// step count it has then, as sb3 does).
    float current_learning_rate() const {
        if (config_.lr_schedule == LrSchedule::constant) return config_.learning_rate;
        const double remaining = 1.0 - static_cast<double>(total_steps_) /
                                           static_cast<double>(config_.lr_horizon);
        return static_cast<float>(config_.learning_rate * std::max(0.0, remaining));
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

    ActorCritic& policy() { return policy_; }
    const ActorCritic& policy() const { return policy_; }
    VecEnv<E>& envs() { return envs_; }
    AdamState& actor_optimizer() { return actor_adam_; }
    AdamState& critic_optimizer() { return critic_adam_; }
    /// The trainer's generator (sampling, shuffling), for checkpoints.
    Rng& rng() { return rng_; }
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
    void sample_actions(const Eigen::Ref<const Matrix>& obs, Eigen::Index base);
    float value_of(const Eigen::Ref<const Matrix>& observation);
    void compute_advantages();
    void update(IterationStats& stats);
    void shuffle();
    void gather(Eigen::Index start, Eigen::Index size);
    MinibatchLoss minibatch_gradients(Eigen::Index size, IterationStats& stats);
    void clip_and_step(float lr);
    float explained_variance() const;

    PpoConfig config_;
    VecEnv<E> envs_;
    ActorCritic policy_;
    Rng rng_;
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
Ppo<E>::Ppo(const E& prototype, PpoConfig config, std::uint64_t seed)
    : config_((config.validate(),
               check_training_memory(
                   estimate_training_memory(observation_size_of(prototype),
                                            action_space_of(prototype), config, sizeof(E)),
                   config),
               std::move(config))),
      envs_(std::vector<E>(config_.n_envs, prototype), Rng(seed).split(), config_.env_threads),
      policy_(envs_.observation_size(), envs_.action_space(), config_.network),
      rng_(seed),
      team_(std::make_unique<ThreadTeam>(config_.learner_threads)) {
    policy_.init(rng_);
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
    IterationStats stats;
    const auto t0 = std::chrono::steady_clock::now();
    collect_rollout();
    const auto t1 = std::chrono::steady_clock::now();
    update_policy(stats);
    const auto t2 = std::chrono::steady_clock::now();
    ++iterations_;
    stats.total_steps = total_steps_;
    stats.collect_seconds = std::chrono::duration<double>(t1 - t0).count();
    stats.update_seconds = std::chrono::duration<double>(t2 - t1).count();
    stats.value_pass_seconds = value_pass_seconds_;
    stats.episodes = envs_.take_finished_episodes();
    return stats;
}

// ---- Phase 1: collect n_steps transitions from every copy --------------------------------

// An exception while collecting (from the environment, a mask, a non-finite value) discards the
// rollout in progress: the step count goes back to where the iteration began, the episodes it
// finished are dropped, and every copy is reset at the start of the next collection, so a
// trainer that has thrown can be called again. Parameters and optimiser are not touched here.
template <Environment E>
void Ppo<E>::collect_rollout() {
    const long long steps_before = total_steps_;
    try {
        if (envs_need_reset_) {
            envs_.reset();
            envs_need_reset_ = false;
        }
        collect_steps();
    } catch (...) {
        total_steps_ = steps_before;
        envs_need_reset_ = true;
        (void)envs_.take_finished_episodes();
        throw;
    }
}

template <Environment E>
void Ppo<E>::collect_steps() {
    const int n_envs = config_.n_envs;
    for (int t = 0; t < config_.n_steps; ++t) {
        const Eigen::Index base = static_cast<Eigen::Index>(t) * n_envs;
        const auto obs = envs_.observations();  // observation_size x n_envs
        rollout_observations_.middleCols(base, n_envs) = obs;
        {
            const FlushDenormals flush(config_.flush_denormals);
            sample_actions(obs, base);
        }
        rollout_masks_.middleCols(base, n_envs) = envs_.masks();  // as the choices saw them
        try {
            envs_.step(step_actions_);
        } catch (const NonFiniteError& err) {
            throw NonFiniteError("PPO update " + std::to_string(iterations_ + 1) +
                                 " (collection): " + err.what());
        }
        for (int e = 0; e < n_envs; ++e) {
            rewards_[base + e] = envs_.rewards()(e) * config_.reward_scale;
            ends_[base + e] = envs_.terminated(e)   ? StepEnd::terminated
                              : envs_.truncated(e) ? StepEnd::truncated
                                                   : StepEnd::none;
            if (ends_[base + e] == StepEnd::truncated)
                bootstrap_values_[base + e] = value_of(envs_.final_observations().col(e));
        }
        total_steps_ += n_envs;
    }
    const FlushDenormals flush(config_.flush_denormals);
    const Matrix& last = policy_.critic().forward(envs_.observations(), critic_ws_);
    for (int e = 0; e < n_envs; ++e) last_values_[e] = last(0, e);
    // The values do not steer the collection, so the critic runs once over the whole rollout
    // in large batches (a matrix product) instead of once per step (a matrix-vector product
    // that reads every weight for one column).
    const Eigen::Index n = rollout_size();
    const auto value_pass_start = std::chrono::steady_clock::now();
    for (Eigen::Index start = 0; start < n; start += value_batch) {
        const Eigen::Index size = std::min(value_batch, n - start);
        const Matrix& values =
            policy_.critic().forward(rollout_observations_.middleCols(start, size), value_ws_);
        for (Eigen::Index i = 0; i < size; ++i) values_[start + i] = values(0, i);
    }
    value_pass_seconds_ =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - value_pass_start).count();
}

// Samples every copy's action for rollout step `base / n_envs`. With conditional masks each
// component is sampled after its mask is known, the mask following the choices before it.
template <Environment E>
void Ppo<E>::sample_actions(const Eigen::Ref<const Matrix>& obs, Eigen::Index base) {
    const int n_envs = config_.n_envs;
    const std::size_t k = static_cast<std::size_t>(components());
    const Matrix& logits = policy_.actor().forward(obs, actor_ws_);
    const std::span<const int> nvec = action_space().nvec;
    if constexpr (VecEnv<E>::conditional_masks) {
        dist_.prepare(logits, envs_.masks(), nvec);
        for (int c = 0; c < components(); ++c) {
            for (int e = 0; e < n_envs; ++e)
                envs_.component_mask(e, std::span<const int>(step_actions_).subspan(e * k, k), c);
            dist_.compute_component(logits, envs_.masks(), c);
            for (int e = 0; e < n_envs; ++e)
                step_actions_[e * k + c] = dist_.sample_component(e, c, rng_);
        }
    } else {
        dist_.compute(logits, envs_.masks(), nvec);
        for (int e = 0; e < n_envs; ++e)
            dist_.sample(e, rng_, std::span<int>(step_actions_).subspan(e * k, k));
    }
    for (int e = 0; e < n_envs; ++e) {
        const std::span<const int> chosen = std::span<const int>(step_actions_).subspan(e * k, k);
        std::copy(chosen.begin(), chosen.end(), actions_.begin() + (base + e) * k);
        log_probs_[base + e] = dist_.log_prob(e, chosen);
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
    compute_gae(rewards_, values_, ends_, bootstrap_values_, last_values_, config_.n_envs,
                config_.gamma, config_.gae_lambda, advantages_, returns_);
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
    const FlushDenormals flush(config_.flush_denormals);
    const Eigen::Index n = rollout_size();
    const float lr = stats.learning_rate;
    for (Eigen::Index i = 0; i < n; ++i) permutation_[i] = i;
    double policy_loss_sum = 0, value_loss_sum = 0, entropy_sum = 0, clip_sum = 0;
    long long minibatches = 0, samples = 0;
    bool keep_training = true;
    for (int epoch = 0; epoch < config_.n_epochs && keep_training; ++epoch) {
        shuffle();
        double kl_sum = 0;
        long long kl_count = 0;
        for (Eigen::Index start = 0; start < n; start += config_.batch_size) {
            const Eigen::Index size = std::min<Eigen::Index>(config_.batch_size, n - start);
            gather(start, size);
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
            policy_loss_sum += r.policy_loss;
            value_loss_sum += r.value_loss;
            entropy_sum += r.entropy * size;
            clip_sum += r.clipped;
            samples += size;
            ++minibatches;
        }
        stats.approx_kl = kl_count ? static_cast<float>(kl_sum / kl_count) : 0.0f;
        if (keep_training) ++stats.epochs_run;
    }
    if (minibatches > 0) {
        stats.policy_loss = static_cast<float>(policy_loss_sum / minibatches);
        stats.value_loss = static_cast<float>(value_loss_sum / minibatches);
        stats.entropy = static_cast<float>(entropy_sum / samples);
        stats.entropy_loss = -stats.entropy;
        stats.clip_fraction = static_cast<float>(clip_sum / samples);
    }
    stats.explained_variance = explained_variance();

}

template <Environment E>
void Ppo<E>::shuffle() {
    for (Eigen::Index i = static_cast<Eigen::Index>(permutation_.size()) - 1; i > 0; --i)
        std::swap(permutation_[i], permutation_[rng_.below(static_cast<std::uint64_t>(i) + 1)]);

}

template <Environment E>
void Ppo<E>::gather(Eigen::Index start, Eigen::Index size) {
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
        const Eigen::Index i = permutation_[start + b];
        mb_indices_[b] = i;
        mb_observations_.col(b) = rollout_observations_.col(i);
        mb_masks_.col(b) = rollout_masks_.col(i);
        mb_advantages_(b) = advantages_[i];
    }
    if (config_.normalize_advantage && size > 1) {
        const float mean = mb_advantages_.mean();
        // unbiased standard deviation, as torch.std
        const float var = (mb_advantages_.array() - mean).square().sum() /
                          static_cast<float>(size - 1);
        mb_advantages_.array() = (mb_advantages_.array() - mean) / (std::sqrt(var) + 1e-8f);
    }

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
    const Vector& actor_g = policy_.actor().gradients();
    const Vector& critic_g = policy_.critic().gradients();
    const double actor_sq = policy_.actor().gradient_squared_norm(actor_ws_);
    const double critic_sq = policy_.critic().gradient_squared_norm(critic_ws_);
    if (!std::isfinite(actor_sq) || !std::isfinite(critic_sq))
        throw NonFiniteLossError("PPO update " + std::to_string(iterations_ + 1) +
                                 ": non-finite gradient (" +
                                 (std::isfinite(actor_sq) ? "critic" : "actor") + ")");
    // as torch's clip_grad_norm_: scale by max_norm / (norm + 1e-6) when norm > max_norm
    const auto scale = [&](double squared) {
        const float norm = static_cast<float>(std::sqrt(squared));
        return norm > config_.max_grad_norm ? config_.max_grad_norm / (norm + 1e-6f) : 1.0f;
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
    const Eigen::Index n = rollout_size();
    double mean_r = 0, mean_d = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
        mean_r += returns_[i];
        mean_d += returns_[i] - values_[i];
    }
    mean_r /= n;
    mean_d /= n;
    double var_r = 0, var_d = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
        var_r += (returns_[i] - mean_r) * (returns_[i] - mean_r);
        const double d = returns_[i] - values_[i] - mean_d;
        var_d += d * d;
    }
    if (var_r == 0) return std::numeric_limits<float>::quiet_NaN();
    return static_cast<float>(1.0 - var_d / var_r);

}

}  // namespace maskrl
