#pragma once
/// \file
/// The shape of the actor's and the critic's networks, as settings (PpoConfig::network): no
/// network code, so the settings need none.

#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/detail/finite.hpp"

namespace maskrl {

/// Hidden-layer nonlinearity. The output layer is always linear.
enum class Activation : int { relu = 0, tanh = 1 };

/// One layer of a convolutional trunk (NetworkConfig::conv): a stride-1, unpadded convolution
/// of `kernel` x `kernel` to `out_channels` planes followed by a ReLU, or a 2 x 2 max pool of
/// stride 2 (an odd row or column at the end is dropped, as PyTorch's MaxPool2d(2) does).
struct ConvLayer {
    enum class Kind : int { conv = 0, maxpool2 = 1 };
    Kind kind = Kind::conv;  ///< which layer
    int out_channels = 0;    ///< conv: output planes (maxpool2: 0, it keeps the planes)
    int kernel = 0;          ///< conv: the kernel's side (maxpool2: 0)

    /// A convolution's planes, at most (the trunk, PpoConfig::validate and checkpoints hold it).
    static constexpr int max_out_channels = 4096;
    /// A convolution's kernel side, at most.
    static constexpr int max_kernel = 64;
    /// Layers of a trunk (convolutions and pools), at most.
    static constexpr int max_layers = 64;

    /// A convolution to `out_channels` planes with a `kernel` x `kernel` kernel, then a ReLU.
    static constexpr ConvLayer conv(int out_channels, int kernel) {
        return {Kind::conv, out_channels, kernel};
    }
    /// A 2 x 2 max pool of stride 2.
    static constexpr ConvLayer maxpool2() { return {Kind::maxpool2, 0, 0}; }
    /// "conv16k3" or "maxpool2": what checkpoints and messages write.
    std::string describe() const {
        return kind == Kind::maxpool2
                   ? std::string("maxpool2")
                   : "conv" + std::to_string(out_channels) + "k" + std::to_string(kernel);
    }
    constexpr bool operator==(const ConvLayer&) const = default;
};

/// NetworkConfig::policy_head_gain's largest value: its range is (0, 10].
inline constexpr float max_policy_head_gain = 10.0f;

/// `gain` when it is in (0, max_policy_head_gain]; otherwise std::invalid_argument naming
/// `who` and the value.
inline float checked_policy_head_gain(float gain, const std::string& who) {
    if (!detail::is_finite(gain) || !(gain > 0.0f && gain <= max_policy_head_gain)) {
        char value[32];
        std::snprintf(value, sizeof value, "%g", static_cast<double>(gain));
        throw std::invalid_argument(who + ": NetworkConfig.policy_head_gain = " + value +
                                    ", expected (0, 10]");
    }
    return gain;
}

/// Hidden layer sizes and nonlinearity of the two networks, and an optional convolutional
/// trunk that each network runs on a grid observation before its hidden layers.
struct NetworkConfig {
    std::vector<int> actor_hidden = {64, 64};   ///< actor hidden layers (sb3's default)
    std::vector<int> critic_hidden = {64, 64};  ///< critic hidden layers
    Activation activation = Activation::tanh;   ///< hidden nonlinearity (sb3's default: tanh)
    /// Convolutional layers before the hidden layers, input first (empty: none). Each network
    /// has a trunk of its own; the environment must declare its grid (observation_shape).
    std::vector<ConvLayer> conv = {};
    /// Gain of the orthogonal initialisation of the actor's output layer (PPO's usual 0.01: a
    /// nearly uniform first policy; PyTorch's default layer initialisation is closer to 1).
    float policy_head_gain = 0.01f;
};

}  // namespace maskrl
