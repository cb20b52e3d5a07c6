#pragma once
/// \file
/// The paper's learner for the robot task: sb3-contrib's MaskablePPO as the authors set it up
/// (their networks, gamma 0.999, entropy 0.001, a linear learning rate to 0).

#include "maskrl/network_config.hpp"
#include "maskrl/ppo_config.hpp"

namespace maskrl::envs::nav {

/// The paper's networks: actor [1024, 512, 256], critic [2048, 1024, 512], ReLU.
inline NetworkConfig paper_networks() {
    return {{1024, 512, 256}, {2048, 1024, 512}, Activation::relu};
}

/// The paper's learner: paper_networks(), gamma 0.999, entropy 0.001, and the learning rate
/// falling linearly to 0 over `lr_horizon` steps.
inline PpoConfig paper_learner(long long lr_horizon) {
    PpoConfig c;
    c.gamma = 0.999f;
    c.ent_coef = 0.001f;
    c.lr_schedule = LrSchedule::linear;
    c.lr_horizon = lr_horizon;
    c.network = paper_networks();
    return c;
}

}  // namespace maskrl::envs::nav
