#pragma once
/// \file
/// The Adam optimiser over a flat parameter vector (PyTorch's formulation and defaults).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/matrix.hpp"
#include "maskrl/precision.hpp"
#include "maskrl/thread_team.hpp"

namespace maskrl {

/// Adam moments for one flat parameter vector.
struct AdamState {
    Vector first_moment;   ///< m: running mean of gradients
    Vector second_moment;  ///< v: running mean of squared gradients
    long long steps = 0;   ///< t: updates applied so far

    /// Sized for `n` parameters, zeroed.
    void reset(Eigen::Index n) {
        first_moment.setZero(n);
        second_moment.setZero(n);
        steps = 0;
    }
};

/// Adam's hyperparameters (eps 1e-5 as PPO implementations use, not PyTorch's 1e-8).
struct AdamConfig {
    float beta1 = 0.9f;
    float beta2 = 0.999f;
    float eps = 1e-5f;
};

/// Elements per chunk of the optimiser's passes (256 KiB of floats per array, so one chunk's
/// four arrays stay in a core's L2 cache while it is updated).
inline constexpr Eigen::Index optimiser_chunk = Eigen::Index{1} << 16;

/// Sum of squares of `v`, computed in fixed chunks (float within a chunk, double across them)
/// so the result does not depend on the team's size.
inline double squared_norm(const Vector& v, ThreadTeam* team = nullptr) {
    const Eigen::Index n = v.size();
    const int chunks = static_cast<int>((n + optimiser_chunk - 1) / optimiser_chunk);
    thread_local std::vector<double> caller_partial;
    std::vector<double>& partial = caller_partial;  // the caller's, also inside the workers
    partial.assign(static_cast<std::size_t>(chunks), 0.0);
    const auto chunk = [&](int c) {
        const Eigen::Index begin = c * optimiser_chunk;
        partial[static_cast<std::size_t>(c)] =
            v.segment(begin, std::min(optimiser_chunk, n - begin)).squaredNorm();
    };
    run_chunks(team, chunks, chunk);
    double sum = 0;
    for (double p : partial) sum += p;
    return sum;
}

/// The constants of one Adam step (bias corrections, gradient scale), shared by its blocks.
struct AdamStep {
    float beta1, beta2, eps;
    float grad_scale;   // applied to each gradient before it enters the moments
    float step_size;    // lr / (1 - beta1^t)
    float sqrt_bias2;   // sqrt(1 - beta2^t)

    /// Starts step t + 1 of `state` (counts it) with learning rate `lr` and gradient scale.
    AdamStep(AdamState& state, float lr, const AdamConfig& config, float scale) {
        ++state.steps;
        const double t = static_cast<double>(state.steps);
        beta1 = config.beta1;
        beta2 = config.beta2;
        eps = config.eps;
        grad_scale = scale;
        step_size = lr / static_cast<float>(1.0 - std::pow(double{beta1}, t));
        sqrt_bias2 = static_cast<float>(std::sqrt(1.0 - std::pow(double{beta2}, t)));
    }

    /// Updates one block: parameters p, its gradient g (unscaled), moments m and v. Works in
    /// pieces small enough for the L1 cache, so each array passes through memory once: 512
    /// floats, 2 KiB per array, so the five arrays of a piece (p, g, m, v and the bf16 copy)
    /// stay in L1 together (with pieces of 2 048 the bf16 copy made the step about 1.3 times
    /// slower; at 512 it costs about 2 %, adam_step's benchmark in docs/BENCHMARKS.md). The
    /// scale multiplies the gradient first (not folded into (1 - beta2) * scale^2, which
    /// underflows for a strongly clipped huge gradient), so scaling here gives the same bits
    /// as scaling the gradient beforehand.
    /// With a non-empty `bf16` (as long as p), the updated parameters' bf16 copy is written in
    /// the same pass, while each piece is in cache.
    template <class P, class G, class M, class V>
    void apply(P&& p, const G& g, M&& m, V&& v, std::span<std::uint16_t> bf16 = {}) const {
        constexpr Eigen::Index piece = 512;
        for (Eigen::Index i = 0; i < p.size(); i += piece) {
            const Eigen::Index n = std::min(piece, p.size() - i);
            const auto gi = grad_scale * g.segment(i, n).array();
            auto mi = m.segment(i, n).array();
            auto vi = v.segment(i, n).array();
            mi = beta1 * mi + (1.0f - beta1) * gi;
            vi = beta2 * vi + (1.0f - beta2) * gi.square();
            p.segment(i, n).array() -= step_size * mi / (vi.sqrt() / sqrt_bias2 + eps);
            if (!bf16.empty())
                to_bf16(p.data() + i, bf16.data() + i, static_cast<std::size_t>(n));
        }
    }
};

/// One Adam update of `parameters` from `grad_scale * gradients` with learning rate `lr`:
/// m = b1 m + (1-b1) g; v = b2 v + (1-b2) g^2; p -= lr / (1-b1^t) * m / (sqrt(v/(1-b2^t)) + eps).
/// `grad_scale` folds gradient-norm clipping into the same pass over memory; `team` splits the
/// pass (elementwise, so the result does not depend on it).
/// `bf16`, when not empty, receives the new parameters in bf16 (a network's bf16_parameters()).
inline void adam_step(Vector& parameters, const Vector& gradients, AdamState& state, float lr,
                      const AdamConfig& config, float grad_scale = 1.0f,
                      ThreadTeam* team = nullptr, std::span<std::uint16_t> bf16 = {}) {
    // a state that was never reset to these parameters, or gradients of another network,
    // would be read and written past their ends
    if (gradients.size() != parameters.size() ||
        state.first_moment.size() != parameters.size() ||
        state.second_moment.size() != parameters.size())
        throw std::invalid_argument(
            "adam_step: " + std::to_string(parameters.size()) + " parameters, " +
            std::to_string(gradients.size()) + " gradients and moments of " +
            std::to_string(state.first_moment.size()) + " and " +
            std::to_string(state.second_moment.size()) +
            " values: all four must have the same size (AdamState::reset sizes the moments)");
    if (!bf16.empty() && static_cast<Eigen::Index>(bf16.size()) != parameters.size())
        throw std::invalid_argument("adam_step: bf16 copy of " + std::to_string(bf16.size()) +
                                    " values for " + std::to_string(parameters.size()) +
                                    " parameters");
    const AdamStep step(state, lr, config, grad_scale);
    const Eigen::Index n = parameters.size();
    const int chunks = static_cast<int>((n + optimiser_chunk - 1) / optimiser_chunk);
    const auto chunk = [&](int c) {
        const Eigen::Index begin = c * optimiser_chunk, size = std::min(optimiser_chunk, n - begin);
        step.apply(parameters.segment(begin, size), gradients.segment(begin, size),
                   state.first_moment.segment(begin, size),
                   state.second_moment.segment(begin, size),
                   bf16.empty() ? bf16 : bf16.subspan(static_cast<std::size_t>(begin),
                                                      static_cast<std::size_t>(size)));
    };
    run_chunks(team, chunks, chunk);
}

}  // namespace maskrl
