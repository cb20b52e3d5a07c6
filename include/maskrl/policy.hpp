#pragma once
/// \file
/// The actor-critic pair PPO trains: separate actor (logits) and critic (value) networks, and
/// acting with them under a mask.

#include <array>
#include <cmath>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/network_config.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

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
        : BasicActorCritic(observation_size, ActionSpace::discrete(action_count), net) {}

    /// Builds both networks for `observation_size` inputs and `space` (one logit per entry of
    /// its flat mask).
    BasicActorCritic(int observation_size, ActionSpace space, const NetworkConfig& net)
        : actor_(layer_sizes(observation_size, net.actor_hidden, space.size()), net.activation),
          critic_(layer_sizes(observation_size, net.critic_hidden, 1), net.activation),
          space_(std::move(space)) {}

    /// Takes trained networks (e.g. read from a checkpoint); throws std::invalid_argument when
    /// they do not fit each other or `space`.
    BasicActorCritic(Network actor, Network critic, ActionSpace space)
        : actor_(std::move(actor)), critic_(std::move(critic)), space_(std::move(space)) {
        if (actor_.input_size() != critic_.input_size() || critic_.output_size() != 1 ||
            actor_.output_size() != space_.size())
            throw std::invalid_argument(
                "ActorCritic: an actor of " + std::to_string(actor_.input_size()) + " inputs and " +
                std::to_string(actor_.output_size()) + " outputs, a critic of " +
                std::to_string(critic_.input_size()) + " inputs and " +
                std::to_string(critic_.output_size()) + " outputs, and " + space_.describe() +
                " do not fit together");
    }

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
    /// The action space the actor chooses in.
    const ActionSpace& action_space() const { return space_; }
    /// Entries of the flat mask (the actor's outputs): the number of actions of a Discrete
    /// space.
    int action_count() const { return actor_.output_size(); }
    /// Choices per action (1 for a Discrete space).
    int components() const { return space_.components(); }

    /// Chooses one action per column of `observations` (observation_size x batch) under
    /// `masks` (flat mask entries x batch) into `actions` (batch x components(): sample b's
    /// choices at b * components()): the most probable allowed choices when `deterministic`,
    /// else draws for sample b from `*rngs[b]` (`rngs` may be empty when deterministic).
    /// Const, with the caller's scratch, so threads can share one policy.
    void act(const Eigen::Ref<const Matrix>& observations,
             const Eigen::Ref<const MaskMatrix>& masks, std::span<Rng* const> rngs,
             bool deterministic, std::span<int> actions, Workspace& ws) const {
        const auto batch = static_cast<std::size_t>(observations.cols());
        const auto k = static_cast<std::size_t>(components());
        if (actions.size() != batch * k || (!deterministic && rngs.size() != batch))
            throw std::invalid_argument("ActorCritic::act: " + std::to_string(batch) +
                                        " observations of " + std::to_string(k) +
                                        " choices each, but " + std::to_string(actions.size()) +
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
        actions.resize(static_cast<std::size_t>(observations.cols() * components()));
        choose(observations, masks, deterministic, actions, ws_,
               [&](std::size_t) -> Rng& { return rng; });
    }

    /// Inference for one observation: the most probable action its mask allows (`mask`: one
    /// entry per action, true = allowed), for a Discrete space. No Eigen types and no
    /// generator; const and safe to call from several threads; after the first call on a
    /// thread (for a policy of this size) it allocates nothing.
    int act_greedy(std::span<const float> observation, std::span<const bool> mask) const {
        return act_one(observation, mask, nullptr);
    }
    /// The same for any space: one choice per component into `action` (components()).
    void act_greedy(std::span<const float> observation, std::span<const bool> mask,
                    std::span<int> action) const {
        act_one(observation, mask, nullptr, action);
    }
    /// Samples one choice per component into `action` (any space).
    void act_sampled(std::span<const float> observation, std::span<const bool> mask, Rng& rng,
                     std::span<int> action) const {
        act_one(observation, mask, &rng, action);
    }
    /// As act_greedy(), with the mask as a Mask<N>.
    template <int N>
    int act_greedy(std::span<const float> observation, Mask<N> mask) const {
        return act_one(observation, mask_values(mask), nullptr);
    }
    /// Inference for one observation, sampling the masked policy with `rng`.
    int act_sampled(std::span<const float> observation, std::span<const bool> mask,
                    Rng& rng) const {
        return act_one(observation, mask_values(mask), &rng);
    }
    /// As act_sampled(), with the mask as a Mask<N>.
    template <int N>
    int act_sampled(std::span<const float> observation, Mask<N> mask, Rng& rng) const {
        return act_one(observation, mask_values(mask), &rng);
    }

private:
    // One thread's buffers for the one-observation calls.
    struct OneShot {
        Matrix observation;
        MaskMatrix mask;
        Workspace ws;
    };

    template <int N>
    static std::array<bool, N> mask_values(Mask<N> mask) {
        std::array<bool, N> values{};
        for (int a = 0; a < N; ++a) values[static_cast<std::size_t>(a)] = mask.allowed(a);
        return values;
    }
    static std::span<const bool> mask_values(std::span<const bool> mask) { return mask; }

    int act_one(std::span<const float> observation, std::span<const bool> mask, Rng* rng) const {
        if (components() > 1)
            throw std::invalid_argument("ActorCritic: " + space_.describe() + " has " +
                                        std::to_string(components()) + " choices per action: "
                                        "pass a span for them");
        int action = 0;
        act_one(observation, mask, rng, {&action, 1});
        return action;
    }

    void act_one(std::span<const float> observation, std::span<const bool> mask, Rng* rng,
                 std::span<int> action) const {
        const auto inputs = static_cast<std::size_t>(observation_size());
        const auto actions = static_cast<std::size_t>(action_count());
        if (action.size() != static_cast<std::size_t>(components()))
            throw std::invalid_argument("ActorCritic: an action of " +
                                        std::to_string(action.size()) + " choices for " +
                                        space_.describe());
        if (observation.size() != inputs || mask.size() != actions)
            throw std::invalid_argument("ActorCritic: got an observation of " +
                                        std::to_string(observation.size()) + " values and a mask "
                                        "of " + std::to_string(mask.size()) + ", the policy takes " +
                                        std::to_string(inputs) + " and has " +
                                        std::to_string(actions) + " actions");
        thread_local OneShot one;
        if (one.observation.rows() != observation_size()) one.observation.resize(observation_size(), 1);
        if (one.mask.rows() != action_count()) one.mask.resize(action_count(), 1);
        for (std::size_t k = 0; k < inputs; ++k)
            one.observation(static_cast<Eigen::Index>(k), 0) = static_cast<T>(observation[k]);
        for (std::size_t a = 0; a < actions; ++a) one.mask(static_cast<Eigen::Index>(a), 0) = mask[a];
        choose(one.observation, one.mask, rng == nullptr, action, one.ws,
               [&](std::size_t) -> Rng& { return *rng; });
    }

    template <class RngOf>
    void choose(const Eigen::Ref<const Matrix>& observations,
                const Eigen::Ref<const MaskMatrix>& masks, bool deterministic,
                std::span<int> actions, Workspace& ws, RngOf&& rng_of) const {
        if (space_.nvec.empty())
            throw std::logic_error("ActorCritic: acting with a default-constructed policy (it "
                                   "has no networks)");
        auto& dist = ws.distribution;
        dist.compute(actor_.forward(observations, ws.network), masks, space_.nvec);
        const auto k = static_cast<std::size_t>(components());
        for (std::size_t b = 0; b < actions.size() / k; ++b) {
            const auto column = static_cast<Eigen::Index>(b);
            const std::span<int> choices = actions.subspan(b * k, k);
            if (deterministic)
                dist.argmax(column, choices);
            else
                dist.sample(column, rng_of(b), choices);
        }
    }

    static std::vector<int> layer_sizes(int in, const std::vector<int>& hidden, int out) {
        std::vector<int> sizes{in};
        sizes.insert(sizes.end(), hidden.begin(), hidden.end());
        sizes.push_back(out);
        return sizes;
    }

    Network actor_, critic_;
    ActionSpace space_;
    Workspace ws_;
};

/// The float actor-critic PPO trains.
using ActorCritic = BasicActorCritic<float>;
/// Scratch of ActorCritic::act.
using ActWorkspace = BasicActWorkspace<float>;

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that uses them.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template class BasicActorCritic<float>;
#endif

}  // namespace maskrl
