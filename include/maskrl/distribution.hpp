#pragma once
/// \file
/// The masked categorical distribution over discrete actions.
///
/// Masked actions get the logit `masked_logit` (a large negative number, never -inf or NaN), so
/// their probability is exactly 0 in float, the log-softmax's maximum is taken over allowed
/// entries only, and the entropy sums only over allowed actions (a masked term would be
/// 0 * log 0). Everything works on batches: one column per sample.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "maskrl/errors.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// Logit given to masked actions (as sb3-contrib's MaskablePPO does).
inline constexpr float masked_logit = -1e8f;

/// Probabilities and log-probabilities of a batch of masked categorical distributions,
/// computed in `T` (PPO uses `MaskedCategorical`, float).
template <class T>
class BasicMaskedCategorical {
public:
    using Matrix = MatrixOf<T>;  ///< actions x batch
    using Vector = VectorOf<T>;  ///< one sample's actions

    /// Computes the distributions from `logits` (actions x batch) and `mask` (same shape).
    /// Throws std::invalid_argument on a shape mismatch or a column with no allowed action,
    /// NonFiniteError on a NaN or infinite logit of an allowed action.
    void compute(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const MaskMatrix>& mask) {
        if (logits.rows() != mask.rows() || logits.cols() != mask.cols())
            throw std::invalid_argument("MaskedCategorical: logits are " + shape(logits) +
                                        " but the mask is " + shape(mask));
        const Eigen::Index actions = logits.rows(), batch = logits.cols();
        if (log_probs_.rows() != actions || log_probs_.cols() != batch) {
            log_probs_.resize(actions, batch);
            probs_.resize(actions, batch);
        }
        mask_ = mask;
        // Branch-free on the mask (selects, not jumps): a random pattern of masked actions
        // would otherwise cost a mispredicted branch per logit, and masking would not be free.
        constexpr T minus_inf = -std::numeric_limits<T>::infinity();
        for (Eigen::Index b = 0; b < batch; ++b) {
            T max_logit = minus_inf;
            bool finite = true;
            for (Eigen::Index a = 0; a < actions; ++a) {
                const bool allowed = mask(a, b);
                const T z = logits(a, b);
                max_logit = std::max(max_logit, allowed ? z : minus_inf);
                finite &= !allowed | std::isfinite(z);
            }
            if (!finite)
                throw NonFiniteError("MaskedCategorical: sample " + std::to_string(b) +
                                        " has a non-finite logit (NaN or infinite): the network "
                                        "or its input diverged");
            if (max_logit == minus_inf)
                throw std::invalid_argument("MaskedCategorical: sample " + std::to_string(b) +
                                            " has every action masked");
            T sum = 0;
            for (Eigen::Index a = 0; a < actions; ++a) {
                // exp(-inf) = 0 exactly for a masked action, whatever its logit
                const T p = std::exp(mask(a, b) ? logits(a, b) - max_logit : minus_inf);
                probs_(a, b) = p;
                sum += p;
            }
            const T log_sum = std::log(sum);
            const T inv_sum = T(1) / sum;
            for (Eigen::Index a = 0; a < actions; ++a) {
                const bool allowed = mask(a, b);
                log_probs_(a, b) = allowed ? logits(a, b) - max_logit - log_sum : T(masked_logit);
                probs_(a, b) *= inv_sum;
            }
        }
    }

    /// Probabilities, actions x batch; exactly 0 for masked actions.
    const Matrix& probs() const { return probs_; }
    /// Log-probabilities, actions x batch; `masked_logit` for masked actions.
    const Matrix& log_probs() const { return log_probs_; }

    /// log p(action) for sample b.
    T log_prob(Eigen::Index b, int action) const { return log_probs_(action, b); }

    /// Entropy of sample b, summed over allowed actions only.
    T entropy(Eigen::Index b) const {
        T h = 0;
        for (Eigen::Index a = 0; a < probs_.rows(); ++a)
            h -= mask_(a, b) ? probs_(a, b) * log_probs_(a, b) : T(0);
        return h;
    }

    /// Draws an action for sample b; never returns a masked action.
    int sample(Eigen::Index b, Rng& rng) const {
        const T u = static_cast<T>(rng.uniform());
        T cumulative = 0;
        int last_allowed = -1;
        for (Eigen::Index a = 0; a < probs_.rows(); ++a) {
            // a masked action adds exactly 0, so it can never be the one u falls into; the
            // fallback below keeps to actions of nonzero probability (never masked ones)
            last_allowed = probs_(a, b) > T(0) ? static_cast<int>(a) : last_allowed;
            cumulative += probs_(a, b);
            if (u < cumulative) return last_allowed;
        }
        return last_allowed;  // u fell beyond the float sum's rounding: the last possible action
    }

    /// The most probable allowed action of sample b (lowest index on ties).
    int argmax(Eigen::Index b) const {
        int best = -1;
        for (Eigen::Index a = 0; a < probs_.rows(); ++a)
            if (mask_(a, b) && (best < 0 || probs_(a, b) > probs_(best, b)))
                best = static_cast<int>(a);
        return best;
    }

    /// d log p(action) / d logits for sample b, written into `out` (actions):
    /// log p_k = z_k - logsumexp(z)  =>  d/dz_j = [j = k] - p_j  (0 for masked j).
    void d_log_prob_d_logits(Eigen::Index b, int action, Eigen::Ref<Vector> out) const {
        for (Eigen::Index a = 0; a < probs_.rows(); ++a) out(a) = -probs_(a, b);
        out(action) += T(1);
    }

    /// d entropy / d logits for sample b, written into `out` (actions):
    /// H = -sum p log p  =>  dH/dz_j = -p_j (log p_j + H)  (0 for masked j, where p_j = 0).
    void d_entropy_d_logits(Eigen::Index b, Eigen::Ref<Vector> out) const {
        const T h = entropy(b);
        for (Eigen::Index a = 0; a < probs_.rows(); ++a)
            out(a) = mask_(a, b) ? -probs_(a, b) * (log_probs_(a, b) + h) : T(0);
    }

private:
    template <class M>
    static std::string shape(const M& m) {
        return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
    }

    Matrix probs_;
    Matrix log_probs_;
    MaskMatrix mask_;
};

/// The float distribution PPO trains with.
using MaskedCategorical = BasicMaskedCategorical<float>;

}  // namespace maskrl
