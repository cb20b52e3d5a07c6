#pragma once
/// \file
/// The actor-critic pair PPO trains: separate actor (logits) and critic (value) networks, and
/// acting with them under a mask.

#include <cmath>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/distribution.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// Hidden layer sizes and nonlinearity of the two networks.
struct NetworkConfig {
    std::vector<int> actor_hidden = {64, 64};   ///< actor hidden layers (sb3's default)
    std::vector<int> critic_hidden = {64, 64};  ///< critic hidden layers
    Activation activation = Activation::tanh;   ///< hidden nonlinearity (sb3's default: tanh)

    /// The paper's networks: actor [1024, 512, 256], critic [2048, 1024, 512], ReLU.
    static NetworkConfig paper() { return {{1024, 512, 256}, {2048, 1024, 512}, Activation::relu}; }
};

/// Scratch of BasicActorCritic::act: keep one per thread, so acting allocates only when the
/// batch size changes.
template <class T>
struct BasicActWorkspace {
    BasicMlpWorkspace<T> network;            ///< the actor's forward pass
    BasicMaskedCategorical<T> distribution;  ///< the masked distributions of the batch
};

/// Actor and critic MLPs over the same observation, computing in `T` (PPO: `ActorCritic`).
template <class T>
class BasicActorCritic {
  public:
    using Matrix = MatrixOf<T>;              ///< observations x batch
    using Network = BasicMlp<T>;             ///< the actor's and the critic's type
    using Workspace = BasicActWorkspace<T>;  ///< scratch of act()

    BasicActorCritic() = default;

    /// Builds both networks for `observation_size` inputs and `action_count` actions.
    BasicActorCritic(int observation_size, int action_count, const NetworkConfig& net)
        : actor_(layer_sizes(observation_size, net.actor_hidden, action_count), net.activation),
          critic_(layer_sizes(observation_size, net.critic_hidden, 1), net.activation) {}

    /// Orthogonal initialisation with the usual PPO gains: sqrt(2) hidden, 0.01 policy head,
    /// 1 value head.
    void init(Rng& rng) {
        actor_.init_orthogonal(rng, std::sqrt(T(2)), T(0.01));
        critic_.init_orthogonal(rng, std::sqrt(T(2)), T(1));
    }

    Network& actor() { return actor_; }
    const Network& actor() const { return actor_; }
    Network& critic() { return critic_; }
    const Network& critic() const { return critic_; }

    /// Observation size both networks expect.
    int observation_size() const { return actor_.input_size(); }
    /// Number of actions.
    int action_count() const { return actor_.output_size(); }

    /// Chooses one action per column of `observations` (observation_size x batch) under
    /// `masks` (actions x batch) into `actions` (batch): the most probable allowed action when
    /// `deterministic`, else a draw for sample b from `*rngs[b]` (`rngs` may be empty when
    /// deterministic). Const, with the caller's scratch, so threads can share one policy.
    void act(const Eigen::Ref<const Matrix>& observations,
             const Eigen::Ref<const MaskMatrix>& masks, std::span<Rng* const> rngs,
             bool deterministic, std::span<int> actions, Workspace& ws) const {
        const auto batch = static_cast<std::size_t>(observations.cols());
        if (actions.size() != batch || (!deterministic && rngs.size() != batch))
            throw std::invalid_argument("ActorCritic::act: " + std::to_string(batch) +
                                        " observations but " + std::to_string(actions.size()) +
                                        " action slots and " + std::to_string(rngs.size()) +
                                        " generators");
        choose(observations, masks, deterministic, actions, ws,
               [&](std::size_t b) -> Rng& { return *rngs[b]; });
    }

    /// As above with one generator drawing for the samples in column order, the scratch kept
    /// in this object.
    void act(const Eigen::Ref<const Matrix>& observations,
             const Eigen::Ref<const MaskMatrix>& masks, Rng& rng, bool deterministic,
             std::vector<int>& actions) {
        actions.resize(static_cast<std::size_t>(observations.cols()));
        choose(observations, masks, deterministic, actions, ws_,
               [&](std::size_t) -> Rng& { return rng; });
    }

  private:
    template <class RngOf>
    void choose(const Eigen::Ref<const Matrix>& observations,
                const Eigen::Ref<const MaskMatrix>& masks, bool deterministic,
                std::span<int> actions, Workspace& ws, RngOf&& rng_of) const {
        auto& dist = ws.distribution;
        dist.compute(actor_.forward(observations, ws.network), masks);
        for (std::size_t b = 0; b < actions.size(); ++b) {
            const auto column = static_cast<Eigen::Index>(b);
            actions[b] = deterministic ? dist.argmax(column) : dist.sample(column, rng_of(b));
        }
    }

    static std::vector<int> layer_sizes(int in, const std::vector<int>& hidden, int out) {
        std::vector<int> sizes{in};
        sizes.insert(sizes.end(), hidden.begin(), hidden.end());
        sizes.push_back(out);
        return sizes;
    }

    Network actor_, critic_;
    Workspace ws_;
};

/// The float actor-critic PPO trains.
using ActorCritic = BasicActorCritic<float>;
/// Scratch of ActorCritic::act.
using ActWorkspace = BasicActWorkspace<float>;

}  // namespace maskrl
