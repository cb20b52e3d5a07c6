#pragma once
/// \file
/// The shape of the actor's and the critic's networks, as settings (PpoConfig::network): no
/// network code, so the settings need none.

#include <vector>

namespace maskrl {

/// Hidden-layer nonlinearity. The output layer is always linear.
enum class Activation : int { relu = 0, tanh = 1 };

/// Hidden layer sizes and nonlinearity of the two networks.
struct NetworkConfig {
    std::vector<int> actor_hidden = {64, 64};   ///< actor hidden layers (sb3's default)
    std::vector<int> critic_hidden = {64, 64};  ///< critic hidden layers
    Activation activation = Activation::tanh;   ///< hidden nonlinearity (sb3's default: tanh)
};

}  // namespace maskrl
