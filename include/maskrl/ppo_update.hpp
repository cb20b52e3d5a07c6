#pragma once
/// \file
/// PPO's update, for every trainer: the clipped loss of one minibatch with its gradients
/// (ppo_loss), and the loop over epochs and minibatches with target_kl's early stop
/// (detail::run_update). Ppo (MLP policies, one shard or several, one rank or several) and
/// RecurrentPpo (GRU policies) differ only in how a minibatch's gradient is computed and
/// reduced, which they pass in; the loop, the statistics, the loss, the clip and the checks
/// are the ones below.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/detail/finite.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/random.hpp"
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
    /// share of samples with |ratio - 1| > clip_range (per_component_ratio: some component's)
    float clip_fraction = 0.0f;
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

/// The PPO loss of one minibatch and its parts.
struct MinibatchLoss {
    float policy_loss = 0;   ///< -mean(min(ratio A, clip(ratio) A))
    float value_loss = 0;    ///< mean((V' - R)^2), V' the (optionally clipped) prediction
    float entropy = 0;       ///< mean entropy of the masked distributions
    float approx_kl = 0;     ///< mean((ratio - 1) - log ratio)
    long long clipped = 0;   ///< samples with |ratio - 1| > clip_range (some component's)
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
/// other inputs are per sample (`actions`: one choice per component, B x components;
/// `old_component_log_probs`: each choice's log-probability when it was drawn, components x
/// B, read only under PpoConfig::per_component_ratio, where the surrogate is the mean over
/// the K components of min(ratio_c A, clip(ratio_c) A)); `scratch` is an `actions` vector.
inline MinibatchLoss ppo_loss(const MaskedCategorical& dist, const Eigen::Ref<const Matrix>& values,
                              std::span<const int> actions, const Vector& old_log_probs,
                              const Matrix& old_component_log_probs, const Vector& advantages,
                              const Vector& returns, const Vector& old_values,
                              const PpoConfig& config, Matrix& d_loss_d_logits,
                              Matrix& d_loss_d_values, Vector& scratch) {
    MinibatchLoss r;
    const Eigen::Index size = values.cols();
    const float inv_b = 1.0f / static_cast<float>(size);
    const float clip = config.clip_range;
    double kl = 0, policy_loss = 0, value_loss = 0, entropy = 0;
    const auto k = static_cast<std::size_t>(dist.components());
    const Eigen::Index actions_n = dist.probs().rows();
    // every input is per sample of this minibatch: a shorter one would be read past its end
    const auto sized = [&](Eigen::Index n) { return n == size; };
    if (values.rows() != 1 || dist.probs().cols() != size ||
        actions.size() != static_cast<std::size_t>(size) * k || !sized(old_log_probs.size()) ||
        !sized(advantages.size()) || !sized(returns.size()) || !sized(old_values.size()) ||
        d_loss_d_logits.rows() != actions_n || d_loss_d_logits.cols() != size ||
        d_loss_d_values.rows() != 1 || d_loss_d_values.cols() != size ||
        scratch.size() != actions_n)
        throw std::invalid_argument(
            "ppo_loss: for " + std::to_string(size) + " samples (values " +
            std::to_string(values.rows()) + " x " + std::to_string(size) +
            ") of " + std::to_string(actions_n) + " logits and " + std::to_string(k) +
            " components, got distributions of " + std::to_string(dist.probs().cols()) +
            " samples, " + std::to_string(actions.size()) + " choices, " +
            std::to_string(old_log_probs.size()) + " / " + std::to_string(advantages.size()) +
            " / " + std::to_string(returns.size()) + " / " + std::to_string(old_values.size()) +
            " old log-probabilities / advantages / returns / old values, gradients " +
            std::to_string(d_loss_d_logits.rows()) + " x " +
            std::to_string(d_loss_d_logits.cols()) + " and " +
            std::to_string(d_loss_d_values.rows()) + " x " +
            std::to_string(d_loss_d_values.cols()) + ", scratch " +
            std::to_string(scratch.size()));
    const bool per_component = config.per_component_ratio && k > 1;
    if (per_component && (old_component_log_probs.rows() != static_cast<Eigen::Index>(k) ||
                          old_component_log_probs.cols() < size))
        throw std::invalid_argument(
            "ppo_loss: per_component_ratio needs " + std::to_string(k) + " x " +
            std::to_string(size) + " old log-probabilities, got " +
            std::to_string(old_component_log_probs.rows()) + " x " +
            std::to_string(old_component_log_probs.cols()));
    const float inv_k = 1.0f / static_cast<float>(k);
    // the clipped surrogate of one ratio: adds its loss, returns d loss / d log-probability
    // (d(-ratio A)/d ratio = -A times d ratio / d log_prob = ratio where the min takes the
    // unclipped term or the clip is inactive; 0 on the clipped side) and whether it clipped
    const auto surrogate_of = [&](float log_ratio, float advantage, float weight,
                                  bool& outside) {
        const float ratio = std::exp(log_ratio);
        const float clipped_ratio = std::clamp(ratio, 1.0f - clip, 1.0f + clip);
        const float surrogate = ratio * advantage;
        const float clipped_surrogate = clipped_ratio * advantage;
        policy_loss -= weight * std::min(surrogate, clipped_surrogate);
        const bool ratio_inside = ratio >= 1.0f - clip && ratio <= 1.0f + clip;
        outside = outside || !ratio_inside;
        const bool unclipped_active = surrogate <= clipped_surrogate || ratio_inside;
        return unclipped_active ? -advantage * ratio * inv_b * weight : 0.0f;
    };
    for (Eigen::Index b = 0; b < size; ++b) {
        const std::span<const int> action = actions.subspan(static_cast<std::size_t>(b) * k, k);
        const float advantage = advantages(b);
        auto d_logits = d_loss_d_logits.col(b);
        bool outside = false;
        float log_ratio = 0;
        if (per_component) {
            // weights of the components' log-probability gradients, in scratch's first k
            // entries until the entropy's gradient below overwrites them
            for (std::size_t c = 0; c < k; ++c) {
                const auto ci = static_cast<Eigen::Index>(c);
                const float component_log_ratio =
                    dist.component_log_prob(b, static_cast<int>(c), action[c]) -
                    old_component_log_probs(ci, b);
                log_ratio += component_log_ratio;
                scratch(ci) = surrogate_of(component_log_ratio, advantage, inv_k, outside);
            }
            dist.d_component_log_probs_d_logits(
                b, action, std::span<const float>(scratch.data(), k), d_logits);
        } else {
            log_ratio = dist.log_prob(b, action) - old_log_probs(b);
            const float d_loss_d_log_prob = surrogate_of(log_ratio, advantage, 1.0f, outside);
            dist.d_log_prob_d_logits(b, action, d_logits);
            d_logits *= d_loss_d_log_prob;
        }
        if (outside) ++r.clipped;
        const float ratio = std::exp(log_ratio);
        kl += (ratio - 1.0f) - log_ratio;
        entropy += dist.entropy(b);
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

/// Fisher-Yates over `order` with `rng`.
inline void shuffle_in_place(std::vector<Eigen::Index>& order, Rng& rng) {
    for (Eigen::Index i = static_cast<Eigen::Index>(order.size()) - 1; i > 0; --i)
        std::swap(order[i], order[rng.below(static_cast<std::uint64_t>(i) + 1)]);
}

/// Seconds from `start` to now.
inline double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// Sum of squares of `g`, element by element in double: the norm of a gradient summed over
/// shards, where no backward pass took the blocks' norms (and the K-shard bits must not depend
/// on how a team would split it).
inline double serial_squared_norm(const Vector& g) {
    double s = 0;
    for (Eigen::Index i = 0; i < g.size(); ++i) s += static_cast<double>(g(i)) * g(i);
    return s;
}

/// Throws NonFiniteLossError, `update` naming the update ("PPO update 3"), when a minibatch's
/// loss is not finite.
inline void check_finite(const MinibatchLoss& r, const std::string& update) {
    if (!detail::is_finite(r.policy_loss) || !detail::is_finite(r.value_loss) ||
        !detail::is_finite(r.entropy))
        throw NonFiniteLossError(update + ": non-finite loss (policy " +
                                 std::to_string(r.policy_loss) + ", value " +
                                 std::to_string(r.value_loss) + ", entropy " +
                                 std::to_string(r.entropy) + ")");
}

/// Throws std::invalid_argument, `who` naming the call ("Ppo::set_parameters"), unless the
/// networks of `loaded` have the shapes of those of `ours` and it acts in the same action space:
/// a trainer's workspaces, gradients and Adam's moments are sized for its own networks.
template <class Policy>
void require_same_networks(const Policy& loaded, const Policy& ours, const std::string& who) {
    for (const bool actor : {true, false}) {
        const auto& theirs = actor ? loaded.actor() : loaded.critic();
        const auto& mine = actor ? ours.actor() : ours.critic();
        if (!theirs.same_shape(mine))
            throw std::invalid_argument(who + ": the given " + (actor ? "actor" : "critic") +
                                        " is " + theirs.describe_shape() + "; the trainer's is " +
                                        mine.describe_shape());
    }
    if (loaded.action_space() != ours.action_space())
        throw std::invalid_argument(who + ": the given policy acts in " +
                                    loaded.action_space().describe() + "; the trainer in " +
                                    ours.action_space().describe());
}

/// The factors the actor's and the critic's gradients are scaled by before Adam's step.
struct ClipScales {
    float actor = 1, critic = 1;
};

/// The gradient clip from the two networks' squared gradient norms: over both networks
/// together, or over each alone with clip_grad_per_network. Throws NonFiniteLossError naming
/// the network whose gradient is not finite.
inline ClipScales clip_scales(const PpoConfig& config, double actor_sq, double critic_sq,
                              const std::string& update) {
    if (!detail::is_finite(actor_sq) || !detail::is_finite(critic_sq))
        throw NonFiniteLossError(update + ": non-finite gradient (" +
                                 (detail::is_finite(actor_sq) ? "critic" : "actor") + ")");
    const bool apart = config.clip_grad_per_network;
    return {clip_scale(apart ? actor_sq : actor_sq + critic_sq, config.max_grad_norm),
            clip_scale(apart ? critic_sq : actor_sq + critic_sq, config.max_grad_norm)};
}

/// What a minibatch's gradient pass tells the update loop (over every shard where there are
/// several): the mean losses, the entropy summed over the samples, the mean approx_kl, the
/// clipped samples and the samples.
struct MinibatchOutcome {
    float policy_loss = 0, value_loss = 0;
    double entropy_sum = 0;
    float approx_kl = 0;
    double clipped = 0;
    long long samples = 0;
};

/// PPO's update loop, the same for every policy and reduction. n_epochs passes over the
/// rollout's `items` (samples, or whole sequences), each in the order `shuffle()` leaves,
/// cut into minibatches of `per_minibatch` items. For each minibatch, `gradients(start,
/// count)` computes the loss (and, where the reduction needs them first, the gradients) and
/// returns its MinibatchOutcome; unless approx_kl exceeds 1.5 target_kl, which ends the update
/// before the step (sb3's rule), `step()` then clips and takes the Adam step. Fills the loss
/// statistics, approx_kl (the mean over the last epoch's minibatches) and epochs_run.
template <class Shuffle, class Gradients, class Step>
void run_update(const PpoConfig& config, Eigen::Index items, Eigen::Index per_minibatch,
                Shuffle&& shuffle, Gradients&& gradients, Step&& step, IterationStats& stats) {
    UpdateTotals totals;
    bool keep_training = true;
    for (int epoch = 0; epoch < config.n_epochs && keep_training; ++epoch) {
        shuffle();
        double kl_sum = 0;
        long long kl_count = 0;
        for (Eigen::Index start = 0; start < items; start += per_minibatch) {
            const Eigen::Index count = std::min(per_minibatch, items - start);
            const MinibatchOutcome r = gradients(start, count);
            kl_sum += r.approx_kl;
            ++kl_count;
            if (config.target_kl && r.approx_kl > 1.5f * *config.target_kl) {
                keep_training = false;
                break;
            }
            step();
            totals.add(r.policy_loss, r.value_loss, r.entropy_sum, r.clipped, r.samples);
        }
        stats.approx_kl = kl_count ? static_cast<float>(kl_sum / kl_count) : 0.0f;
        if (keep_training) ++stats.epochs_run;
    }
    totals.write(stats);
}

}  // namespace detail
}  // namespace maskrl
