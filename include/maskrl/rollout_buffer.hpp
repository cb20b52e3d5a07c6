#pragma once
/// \file
/// The rollout buffer: one iteration's transitions as the update reads them (sb3-contrib's
/// MaskableRolloutBuffer holds the same), with their advantages and returns.

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "maskrl/environment.hpp"
#include "maskrl/gae.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/matrix.hpp"

namespace maskrl {

/// n_steps transitions from each of `copies` environment copies, kept in `blocks` blocks of
/// copies / blocks copies each (a data-parallel shard is one block; one block without shards).
/// Within a block the transitions are step-major: copy e's transition of step t is at
/// slot(t, e) = block * n_steps * m + t * m + e % m, m = copies / blocks. A block is laid out
/// as a trainer of that block alone lays out its whole buffer, so a shard computes the same
/// bits as a rank of one shard.
struct RolloutBuffer {
    Matrix observations;  ///< observation_size x rollout
    MaskMatrix masks;     ///< action_count x rollout: the masks the actions were drawn under
    std::vector<int> actions;        ///< rollout x components: each transition's choices
    std::vector<float> log_probs;    ///< of the actions, under the policy that drew them
    /// rollout x components: each choice's log-probability, kept only for
    /// PpoConfig::per_component_ratio with several components (empty otherwise)
    std::vector<float> component_log_probs;
    std::vector<float> values;       ///< the critic's values of the observations
    std::vector<float> rewards;      ///< scaled by reward_scale
    std::vector<StepEnd> ends;       ///< how each step ended its episode
    std::vector<float> bootstrap_values;  ///< at truncated steps: the final observation's value
    std::vector<float> last_values;  ///< per copy: the value of the state after the rollout
    std::vector<float> advantages, returns;  ///< GAE, filled by compute_advantages()

    int n_steps = 0, copies = 0, blocks = 1;

    /// Sized for `n_steps` steps of `copies` copies in `blocks` blocks, zeroed; with
    /// `per_component` (and several components) also component_log_probs.
    void resize(int observation_size, const ActionSpace& space, int steps, int copy_count,
                int block_count, bool per_component = false) {
        n_steps = steps;
        copies = copy_count;
        blocks = block_count;
        const auto n = static_cast<std::size_t>(size());
        observations.setZero(observation_size, size());
        masks.setConstant(space.size(), size(), false);
        actions.assign(n * static_cast<std::size_t>(space.components()), 0);
        if (per_component && space.components() > 1)
            component_log_probs.assign(n * static_cast<std::size_t>(space.components()), 0.0f);
        else
            component_log_probs.clear();
        for (auto* v : {&log_probs, &values, &rewards, &bootstrap_values, &advantages, &returns})
            v->assign(n, 0.0f);
        ends.assign(n, StepEnd::none);
        last_values.assign(static_cast<std::size_t>(copies), 0.0f);
    }

    /// Whether the per-component log-probabilities are kept.
    bool keeps_component_log_probs() const { return !component_log_probs.empty(); }

    /// Records, at `slot`, the log-probability under sample b of `dist` (a
    /// BasicMaskedCategorical) of the choices `chosen`, one per component, and each component's
    /// own where they are kept.
    template <class Distribution>
    void record_log_probs(std::size_t slot, const Distribution& dist, Eigen::Index b,
                          std::span<const int> chosen) {
        log_probs[slot] = dist.log_prob(b, chosen);
        if (!keeps_component_log_probs()) return;
        const std::size_t k = chosen.size();
        for (std::size_t c = 0; c < k; ++c)
            component_log_probs[slot * k + c] =
                dist.component_log_prob(b, static_cast<int>(c), chosen[c]);
    }

    /// Copies slot i's per-component log-probabilities into column `column` of `out`
    /// (components x minibatch); nothing where they are not kept.
    void copy_component_log_probs(std::size_t i, Matrix& out, Eigen::Index column) const {
        if (!keeps_component_log_probs()) return;
        const auto k = static_cast<std::size_t>(out.rows());
        for (std::size_t c = 0; c < k; ++c)
            out(static_cast<Eigen::Index>(c), column) = component_log_probs[i * k + c];
    }

    /// Transitions in all.
    Eigen::Index size() const { return static_cast<Eigen::Index>(n_steps) * copies; }
    /// Copies per block.
    int copies_per_block() const { return copies / blocks; }
    /// Transitions per block.
    Eigen::Index block_size() const {
        return static_cast<Eigen::Index>(n_steps) * copies_per_block();
    }
    /// Where copy e's transition of step t lies.
    Eigen::Index slot(int t, int e) const {
        const int m = copies_per_block();
        return static_cast<Eigen::Index>(e / m) * block_size() + static_cast<Eigen::Index>(t) * m +
               e % m;
    }

    /// GAE(gamma, lambda) advantages and returns, one block at a time.
    void compute_advantages(float gamma, float gae_lambda) {
        const int m = copies_per_block();
        const auto n = static_cast<std::size_t>(block_size());
        for (int l = 0; l < blocks; ++l) {
            const std::size_t at = static_cast<std::size_t>(l) * n;
            const auto part = [&](auto& v) { return std::span(v).subspan(at, n); };
            const auto in = [&](const auto& v) { return std::span(v).subspan(at, n); };
            compute_gae(in(rewards), in(values), in(ends), in(bootstrap_values),
                        std::span<const float>(last_values)
                            .subspan(static_cast<std::size_t>(l * m), static_cast<std::size_t>(m)),
                        m, gamma, gae_lambda, part(advantages), part(returns));
        }
    }
};

}  // namespace maskrl
