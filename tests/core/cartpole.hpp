#pragma once
// CartPole-v1 with the standard dynamics (Barto, Sutton & Anderson 1983; Gymnasium's constants):
// Euler integration at 0.02 s, failure past 12 degrees or 2.4 m, 500-step time limit.

#include <cmath>
#include <span>

#include "maskrl/environment.hpp"
#include "maskrl/random.hpp"

namespace maskrl::testing {

class CartPole {
public:
    static constexpr int observation_size = 4;
    static constexpr int action_count = 2;

    void reset(std::uint64_t seed, std::span<float> obs) {
        Rng rng(seed);
        for (double& s : state_) s = rng.uniform(-0.05, 0.05);
        steps_ = 0;
        write(obs);
    }

    StepResult step(int action, std::span<float> obs) {
        constexpr double gravity = 9.8, cart_mass = 1.0, pole_mass = 0.1, half_length = 0.5;
        constexpr double total_mass = cart_mass + pole_mass, force_mag = 10.0, tau = 0.02;
        constexpr double pole_moment = pole_mass * half_length;
        auto& [x, x_dot, theta, theta_dot] = state_;
        const double force = action == 1 ? force_mag : -force_mag;
        const double cos_t = std::cos(theta), sin_t = std::sin(theta);
        const double temp = (force + pole_moment * theta_dot * theta_dot * sin_t) / total_mass;
        const double theta_acc =
            (gravity * sin_t - cos_t * temp) /
            (half_length * (4.0 / 3.0 - pole_mass * cos_t * cos_t / total_mass));
        const double x_acc = temp - pole_moment * theta_acc * cos_t / total_mass;
        x += tau * x_dot;
        x_dot += tau * x_acc;
        theta += tau * theta_dot;
        theta_dot += tau * theta_acc;
        ++steps_;
        write(obs);
        const bool failed = x < -2.4 || x > 2.4 || theta < -0.2094395 || theta > 0.2094395;
        return {1.0f, failed, !failed && steps_ >= 500};
    }

private:
    void write(std::span<float> obs) const {
        for (int i = 0; i < 4; ++i) obs[i] = static_cast<float>(state_[i]);
    }
    double state_[4] = {};
    int steps_ = 0;
};

}  // namespace maskrl::testing
