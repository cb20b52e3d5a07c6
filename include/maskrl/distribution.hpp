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
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/detail/finite.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// Logit given to masked actions (as sb3-contrib's MaskablePPO does).
inline constexpr float masked_logit = -1e8f;

/// Probabilities and log-probabilities of a batch of masked categorical distributions,
/// computed in `T` (PPO uses `MaskedCategorical`, float). The rows of a column may be split
/// into components (an ActionSpace's nvec): each component is its own distribution over its
/// rows, and a sample's action is one choice per component, its log-probability and entropy
/// the sums over the components.
template <class T>
class BasicMaskedCategorical {
public:
    using Matrix = MatrixOf<T>;  ///< actions x batch
    using Vector = VectorOf<T>;  ///< one sample's actions

    /// Computes the distributions from `logits` (actions x batch) and `mask` (same shape),
    /// split into components of `nvec` rows each (empty: one component of every row).
    /// Throws std::invalid_argument on a shape mismatch or a component with no allowed
    /// action, NonFiniteError on a NaN or infinite logit of an allowed action.
    void compute(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const MaskMatrix>& mask,
                 std::span<const int> nvec = {}) {
        prepare(logits, mask, nvec);
        for (int c = 0; c < components(); ++c) compute_rows(logits, c);
    }

    /// For masks decided one component at a time: takes the shapes and the components as
    /// compute() does but computes nothing yet; compute_component() then fills them in order.
    void prepare(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const MaskMatrix>& mask,
                 std::span<const int> nvec = {}) {
        if (logits.rows() != mask.rows() || logits.cols() != mask.cols())
            throw std::invalid_argument("MaskedCategorical: logits are " + shape(logits) +
                                        " but the mask is " + shape(mask));
        const Eigen::Index actions = logits.rows(), batch = logits.cols();
        set_components(nvec, actions);
        if (log_probs_.rows() != actions || log_probs_.cols() != batch) {
            log_probs_.resize(actions, batch);
            probs_.resize(actions, batch);
        }
        mask_ = mask;
    }

    /// (Re)computes component c of every sample from `logits` and `mask`, whose rows of
    /// component c may have changed since prepare().
    void compute_component(const Eigen::Ref<const Matrix>& logits,
                           const Eigen::Ref<const MaskMatrix>& mask, int c) {
        if (c < 0 || c >= components())
            throw std::invalid_argument("MaskedCategorical::compute_component: component " +
                                        std::to_string(c) + ", expected 0 to " +
                                        std::to_string(components() - 1));
        if (logits.rows() != probs_.rows() || logits.cols() != probs_.cols() ||
            mask.rows() != probs_.rows() || mask.cols() != probs_.cols())
            throw std::invalid_argument("MaskedCategorical::compute_component: logits " +
                                        shape(logits) + " and mask " + shape(mask) +
                                        "; prepare() was given " + shape(probs_));
        const Eigen::Index r0 = offsets_[c], n = offsets_[c + 1] - offsets_[c];
        mask_.middleRows(r0, n) = mask.middleRows(r0, n);
        compute_rows(logits, c);
    }

    /// Number of components.
    int components() const { return static_cast<int>(offsets_.size()) - 1; }
    /// First row of component c.
    Eigen::Index offset(int c) const { return offsets_[c]; }

    /// Probabilities, actions x batch; exactly 0 for masked actions.
    const Matrix& probs() const { return probs_; }
    /// Log-probabilities, actions x batch; `masked_logit` for masked actions.
    const Matrix& log_probs() const { return log_probs_; }

    /// log p(action) for sample b (one component).
    T log_prob(Eigen::Index b, int action) const { return log_probs_(action, b); }
    /// log p(choice) of component c alone, for sample b.
    T component_log_prob(Eigen::Index b, int c, int choice) const {
        return log_probs_(offsets_[c] + choice, b);
    }
    /// log p(action) for sample b: the sum over components of the chosen entries' log p.
    T log_prob(Eigen::Index b, std::span<const int> action) const {
        T sum = 0;
        for (int c = 0; c < components(); ++c) sum += component_log_prob(b, c, action[c]);
        return sum;
    }

    /// Entropy of sample b, summed over allowed actions only (and over the components).
    T entropy(Eigen::Index b) const;

    /// Draws an action for sample b (one component); never returns a masked action.
    int sample(Eigen::Index b, Rng& rng) const { return sample_component(b, 0, rng); }
    /// Draws component c's choice for sample b (0-based within the component).
    int sample_component(Eigen::Index b, int c, Rng& rng) const {
        const T u = static_cast<T>(rng.uniform());
        T cumulative = 0;
        int last_allowed = -1;
        const Eigen::Index r0 = offsets_[c], n = offsets_[c + 1] - offsets_[c];
        for (Eigen::Index a = 0; a < n; ++a) {
            // a masked action adds exactly 0, so it can never be the one u falls into; the
            // fallback below keeps to actions of nonzero probability (never masked ones)
            last_allowed = probs_(r0 + a, b) > T(0) ? static_cast<int>(a) : last_allowed;
            cumulative += probs_(r0 + a, b);
            if (u < cumulative) return last_allowed;
        }
        return last_allowed;  // u fell beyond the float sum's rounding: the last possible action
    }
    /// Draws one choice per component for sample b into `action`.
    void sample(Eigen::Index b, Rng& rng, std::span<int> action) const {
        for (int c = 0; c < components(); ++c) action[c] = sample_component(b, c, rng);
    }

    /// The most probable allowed action of sample b (one component; lowest index on ties).
    int argmax(Eigen::Index b) const { return argmax_component(b, 0); }
    /// Component c's most probable allowed choice for sample b.
    int argmax_component(Eigen::Index b, int c) const {
        int best = -1;
        const Eigen::Index r0 = offsets_[c], n = offsets_[c + 1] - offsets_[c];
        for (Eigen::Index a = 0; a < n; ++a)
            if (mask_(r0 + a, b) && (best < 0 || probs_(r0 + a, b) > probs_(r0 + best, b)))
                best = static_cast<int>(a);
        return best;
    }
    /// The most probable allowed choice of every component for sample b into `action`.
    void argmax(Eigen::Index b, std::span<int> action) const {
        for (int c = 0; c < components(); ++c) action[c] = argmax_component(b, c);
    }

    /// d log p(action) / d logits for sample b, written into `out` (actions):
    /// log p_k = z_k - logsumexp(z)  =>  d/dz_j = [j = k] - p_j  (0 for masked j).
    void d_log_prob_d_logits(Eigen::Index b, int action, Eigen::Ref<Vector> out) const;
    /// The same for an action of one choice per component: each component's rows as above
    /// (the log-probability is a sum, and a logit belongs to one component).
    void d_log_prob_d_logits(Eigen::Index b, std::span<const int> action,
                             Eigen::Ref<Vector> out) const {
        for (Eigen::Index a = 0; a < probs_.rows(); ++a) out(a) = -probs_(a, b);
        for (int c = 0; c < components(); ++c) out(offsets_[c] + action[c]) += T(1);
    }

    /// sum_c weights[c] * d log p_c(action[c]) / d logits for sample b, written into `out`
    /// (actions): component c's rows are weights[c] ([j = action[c]] - p_j), 0 for masked j.
    void d_component_log_probs_d_logits(Eigen::Index b, std::span<const int> action,
                                        std::span<const T> weights,
                                        Eigen::Ref<Vector> out) const {
        for (int c = 0; c < components(); ++c) {
            const Eigen::Index r0 = offsets_[c], r1 = offsets_[c + 1];
            for (Eigen::Index a = r0; a < r1; ++a) out(a) = -weights[c] * probs_(a, b);
            out(r0 + action[c]) += weights[c];
        }
    }

    /// d entropy / d logits for sample b, written into `out` (actions). With H_c the entropy
    /// of the component holding logit j: H = sum_c H_c, H_c = -sum p log p over c's rows
    ///   =>  dH/dz_j = -p_j (log p_j + H_c)  (0 for masked j, where p_j = 0).
    void d_entropy_d_logits(Eigen::Index b, Eigen::Ref<Vector> out) const;

private:
    void set_components(std::span<const int> nvec, Eigen::Index actions) {
        offsets_.assign(1, 0);
        if (nvec.empty()) {
            offsets_.push_back(actions);
            return;
        }
        for (std::size_t c = 0; c < nvec.size(); ++c) {
            if (nvec[c] < 1)  // a component of no rows, or fewer, would run into the next
                throw std::invalid_argument("MaskedCategorical: component " + std::to_string(c) +
                                            " has " + std::to_string(nvec[c]) +
                                            " choices, expected >= 1");
            offsets_.push_back(offsets_.back() + nvec[c]);
        }
        if (offsets_.back() != actions)
            throw std::invalid_argument("MaskedCategorical: the components have " +
                                        std::to_string(offsets_.back()) + " rows in all, the "
                                        "logits " + std::to_string(actions));
    }

    // Softmax of component c's rows in every column, under the mask.
    void compute_rows(const Eigen::Ref<const Matrix>& logits, int c);

    template <class M>
    static std::string shape(const M& m) {
        return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
    }

    std::vector<Eigen::Index> offsets_{0, 0};  // component c is rows [offsets_[c], offsets_[c+1])
    Matrix probs_;
    Matrix log_probs_;
    MaskMatrix mask_;
};

template <class T>
void BasicMaskedCategorical<T>::compute_rows(const Eigen::Ref<const Matrix>& logits, int c) {
    const Eigen::Index r0 = offsets_[c], r1 = offsets_[c + 1], batch = logits.cols();
    // Branch-free on the mask (selects, not jumps): a random pattern of masked actions
    // would otherwise cost a mispredicted branch per logit, and masking would not be free.
    // No infinity stands in for a masked logit: under -ffast-math the compiler may assume
    // there is none, and the all-masked test would fold away (detail/finite.hpp).
    constexpr T lowest = std::numeric_limits<T>::lowest();
    for (Eigen::Index b = 0; b < batch; ++b) {
        T max_logit = lowest;
        bool finite = true, any_allowed = false;
        for (Eigen::Index a = r0; a < r1; ++a) {
            const bool allowed = mask_(a, b);
            const T z = logits(a, b);
            max_logit = std::max(max_logit, allowed ? z : lowest);
            finite &= !allowed | detail::is_finite(z);
            any_allowed |= allowed;
        }
        if (!finite)
            throw NonFiniteError("MaskedCategorical: sample " + std::to_string(b) +
                                 " has a non-finite logit (NaN or infinite): the network "
                                 "or its input diverged");
        if (!any_allowed)
            throw std::invalid_argument(
                "MaskedCategorical: sample " + std::to_string(b) + " has every action " +
                (components() > 1 ? "of component " + std::to_string(c) + " " : "") +
                "masked");
        T sum = 0;
        for (Eigen::Index a = r0; a < r1; ++a) {
            // a masked action's probability is 0 exactly, whatever its logit: exp(0) is
            // computed for it and discarded, so no logit of it can overflow or be NaN here
            const bool allowed = mask_(a, b);
            const T shifted = allowed ? logits(a, b) - max_logit : T(0);
            const T p = allowed ? std::exp(shifted) : T(0);
            probs_(a, b) = p;
            sum += p;
        }
        const T log_sum = std::log(sum);
        const T inv_sum = T(1) / sum;
        for (Eigen::Index a = r0; a < r1; ++a) {
            const bool allowed = mask_(a, b);
            log_probs_(a, b) = allowed ? logits(a, b) - max_logit - log_sum : T(masked_logit);
            probs_(a, b) *= inv_sum;
        }
    }
}

template <class T>
void BasicMaskedCategorical<T>::d_log_prob_d_logits(Eigen::Index b, int action,
                                                    Eigen::Ref<Vector> out) const {
    for (Eigen::Index a = 0; a < probs_.rows(); ++a) out(a) = -probs_(a, b);
    out(action) += T(1);
}

template <class T>
void BasicMaskedCategorical<T>::d_entropy_d_logits(Eigen::Index b, Eigen::Ref<Vector> out) const {
    for (int c = 0; c < components(); ++c) {
        const Eigen::Index r0 = offsets_[c], r1 = offsets_[c + 1];
        T h = 0;
        for (Eigen::Index a = r0; a < r1; ++a)
            h -= mask_(a, b) ? probs_(a, b) * log_probs_(a, b) : T(0);
        for (Eigen::Index a = r0; a < r1; ++a)
            out(a) = mask_(a, b) ? -probs_(a, b) * (log_probs_(a, b) + h) : T(0);
    }
}

template <class T>
auto BasicMaskedCategorical<T>::entropy(Eigen::Index b) const -> T {
    T h = 0;
    for (Eigen::Index a = 0; a < probs_.rows(); ++a)
        h -= mask_(a, b) ? probs_(a, b) * log_probs_(a, b) : T(0);
    return h;
}

/// The float distribution PPO trains with.
using MaskedCategorical = BasicMaskedCategorical<float>;

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that uses them.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template class BasicMaskedCategorical<float>;
#endif

}  // namespace maskrl
