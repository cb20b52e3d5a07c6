#pragma once
/// \file
/// The actor-critic pair PPO trains: separate actor (logits) and critic (value) networks.

#include <cmath>
#include <vector>

#include "maskrl/distribution.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// Hidden layer sizes and nonlinearity of the two networks.
struct NetworkConfig {
    std::vector<int> actor_hidden = {64, 64};   ///< actor hidden layers (sb3's default)
    std::vector<int> critic_hidden = {64, 64};  ///< critic hidden layers
    Activation activation = Activation::tanh;   ///< hidden nonlinearity (sb3's default: tanh)

    /// The paper's networks: actor [1024, 512, 256], critic [2048, 1024, 512], ReLU.
    static NetworkConfig paper() {
        return {{1024, 512, 256}, {2048, 1024, 512}, Activation::relu};
    }
};

/// Actor and critic MLPs over the same observation.
class ActorCritic {
public:
    ActorCritic() = default;

    /// Builds both networks for `observation_size` inputs and `action_count` actions.
    ActorCritic(int observation_size, int action_count, const NetworkConfig& net)
        : actor_(layer_sizes(observation_size, net.actor_hidden, action_count), net.activation),
          critic_(layer_sizes(observation_size, net.critic_hidden, 1), net.activation) {}

    /// Orthogonal initialisation with the usual PPO gains: sqrt(2) hidden, 0.01 policy head,
    /// 1 value head.
    void init(Rng& rng) {
        actor_.init_orthogonal(rng, std::sqrt(2.0f), 0.01f);
        critic_.init_orthogonal(rng, std::sqrt(2.0f), 1.0f);
    }

    Mlp& actor() { return actor_; }
    const Mlp& actor() const { return actor_; }
    Mlp& critic() { return critic_; }
    const Mlp& critic() const { return critic_; }

    /// Observation size both networks expect.
    int observation_size() const { return actor_.input_size(); }
    /// Number of actions.
    int action_count() const { return actor_.output_size(); }

    /// Chooses one action per column of `observations` (observation_size x batch) under
    /// `masks` (actions x batch): sampled, or the most probable when `deterministic`.
    void act(const Eigen::Ref<const Matrix>& observations, const Eigen::Ref<const MaskMatrix>& masks,
             Rng& rng, bool deterministic, std::vector<int>& actions) {
        dist_.compute(actor_.forward(observations, actor_ws_), masks);
        actions.resize(observations.cols());
        for (Eigen::Index b = 0; b < observations.cols(); ++b)
            actions[b] = deterministic ? dist_.argmax(b) : dist_.sample(b, rng);
    }

private:
    static std::vector<int> layer_sizes(int in, const std::vector<int>& hidden, int out) {
        std::vector<int> sizes{in};
        sizes.insert(sizes.end(), hidden.begin(), hidden.end());
        sizes.push_back(out);
        return sizes;
    }

    Mlp actor_, critic_;
    MlpWorkspace actor_ws_;
    MaskedCategorical dist_;
};

}  // namespace maskrl
