#pragma once
/// \file
/// The Adam optimiser over a flat parameter vector (PyTorch's formulation and defaults).

#include <cmath>

#include "maskrl/mlp.hpp"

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

/// One Adam update of `parameters` from `gradients` with learning rate `lr`:
/// m = b1 m + (1-b1) g; v = b2 v + (1-b2) g^2; p -= lr / (1-b1^t) * m / (sqrt(v/(1-b2^t)) + eps).
inline void adam_step(Vector& parameters, const Vector& gradients, AdamState& state, float lr,
                      const AdamConfig& config) {
    ++state.steps;
    const double t = static_cast<double>(state.steps);
    const float bias1 = static_cast<float>(1.0 - std::pow(double{config.beta1}, t));
    const float sqrt_bias2 = static_cast<float>(std::sqrt(1.0 - std::pow(double{config.beta2}, t)));
    const float step_size = lr / bias1;
    state.first_moment = config.beta1 * state.first_moment + (1.0f - config.beta1) * gradients;
    state.second_moment = config.beta2 * state.second_moment +
                          (1.0f - config.beta2) * gradients.cwiseProduct(gradients);
    parameters.array() -= step_size * state.first_moment.array() /
                          (state.second_moment.array().sqrt() / sqrt_bias2 + config.eps);
}

}  // namespace maskrl
