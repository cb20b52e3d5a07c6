#pragma once
// maskrl-harvest's settings: the four regimes of Huang and Ontanon's comparison, the study's
// PPO settings, and the one function that chooses the networks.

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

#include <maskrl/envs/harvest.hpp>
#include <maskrl/ppo_config.hpp>

namespace harvest_example {

/// How invalid actions are handled, in training and in the final evaluation.
enum class Regime { masking, naive, penalty, removed };

/// The regime's name on the command line and in result.json.
inline std::string_view to_string(Regime r) {
    switch (r) {
        case Regime::masking: return "masking";
        case Regime::naive: return "naive";
        case Regime::penalty: return "penalty";
        case Regime::removed: return "removed";
    }
    return "?";
}

/// Everything one training run is made of.
struct RunSettings {
    int map_size = 4;                  ///< 4, 10, 16 or 24
    Regime regime = Regime::masking;
    float penalty = -0.1f;             ///< reward per invalid action (penalty regime)
    std::uint64_t seed = 1;
    long long steps = 500'000;         ///< environment steps
    int eval_episodes = 10;            ///< episodes of the final evaluation
    bool normalize_observations = true;  ///< the study's running mean and variance, clip 10
    /// The entropy bonus (PpoConfig::ent_coef): the study's 0.01; its code's sign is a
    /// penalty, which -0.01 imitates.
    float ent_coef = 0.01f;
    /// The orthogonal gain of the policy head's initial weights (NetworkConfig::
    /// policy_head_gain): the library's 0.01; the study's code keeps PyTorch's default
    /// initialisation, the scale of a gain of 0.6 (4x4) to 0.8 (10x10 on).
    float policy_head_gain = maskrl::NetworkConfig{}.policy_head_gain;
    /// PpoConfig::per_component_ratio: the study's code clips each component's ratio.
    bool per_component_ratio = false;
};

/// The networks, chosen in this one place: the study's convolutional trunk (each network its
/// own), then one 128-unit ReLU layer and the heads. 4x4: Conv(27->16, k2); 10x10 and 16x16:
/// Conv(16, k3), Conv(32, k3); 24x24: Conv(16, k3), 2x2 max pool, Conv(32, k2), 2x2 max pool
/// (the study names the kernels and the pools there; 16 and 32 planes as on the other maps).
inline maskrl::NetworkConfig harvest_network(int map_size) {
    using maskrl::ConvLayer;
    std::vector<ConvLayer> trunk;
    if (map_size == 4)
        trunk = {ConvLayer::conv(16, 2)};
    else if (map_size == 24)
        trunk = {ConvLayer::conv(16, 3), ConvLayer::maxpool2(), ConvLayer::conv(32, 2),
                 ConvLayer::maxpool2()};
    else
        trunk = {ConvLayer::conv(16, 3), ConvLayer::conv(32, 3)};
    return {{128}, {128}, maskrl::Activation::relu, trunk};
}

/// The layers harvest_network() gives, in words ("conv16k3-conv32k3, dense 128 ReLU").
inline std::string network_layers(int map_size) {
    const maskrl::NetworkConfig n = harvest_network(map_size);
    std::string trunk, dense;
    for (const auto& l : n.conv) trunk += (trunk.empty() ? "" : "-") + l.describe();
    for (const int s : n.actor_hidden) dense += (dense.empty() ? "" : "-") + std::to_string(s);
    return trunk + ", dense " + dense +
           (n.activation == maskrl::Activation::relu ? " ReLU" : " tanh");
}

/// Which networks a run on `map_size` trains (for the log and result.json).
inline std::string network_description(int map_size) {
    return network_layers(map_size) + " on the 27 x " + std::to_string(map_size) + " x " +
           std::to_string(map_size) + " grid (actor and critic each)";
}

/// Steps of one rollout (the study's 2048, one environment).
inline constexpr long long rollout_steps = 2048;

/// The study's PPO settings: one environment, 2048-step rollouts, 10 epochs of 8 minibatches,
/// gamma 0.99, lambda 0.97, clip 0.2, entropy 0.01, learning rate 3e-4 decayed linearly to 0
/// over the run, each network's gradient norm clipped at 0.5, values clipped at 0.2 around
/// the old ones, observations normalised by a running mean and variance clipped at +-10; with
/// the regime's switches. (How maskrl's PPO differs from the study's code: docs/MICRORTS.md.)
inline maskrl::PpoConfig study_config(const RunSettings& s) {
    maskrl::NetworkConfig network = harvest_network(s.map_size);
    network.policy_head_gain = s.policy_head_gain;
    return {.n_envs = 1,
            .n_steps = static_cast<int>(rollout_steps),
            .batch_size = static_cast<int>(rollout_steps / 8),
            .n_epochs = 10,
            .gamma = 0.99f,
            .gae_lambda = 0.97f,
            .clip_range = 0.2f,
            .clip_range_vf = 0.2f,
            .ent_coef = s.ent_coef,
            .max_grad_norm = 0.5f,
            .clip_grad_per_network = true,  // the study steps each network on its own
            .learning_rate = 3e-4f,
            .lr_schedule = maskrl::LrSchedule::linear,
            .lr_horizon = s.steps,
            .invalid_action_penalty = s.regime == Regime::penalty ? s.penalty : 0.0f,
            .naive_masking = s.regime == Regime::naive,
            .per_component_ratio = s.per_component_ratio,
            .normalize_observations = s.normalize_observations,
            .observation_clip = 10.0f,
            .network = std::move(network)};
}

/// The training environment: masked for masking, naive and removed; open for penalty.
inline maskrl::envs::Harvest training_env(const RunSettings& s) {
    return maskrl::envs::Harvest({.map_size = s.map_size, .masked = s.regime != Regime::penalty});
}

}  // namespace harvest_example
