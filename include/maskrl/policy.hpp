#pragma once
/// \file
/// The actor-critic pair PPO trains: separate actor (logits) and critic (value) networks, and
/// acting with them under a mask.
///
/// For an environment with a grid observation (DeclaresGrid) and a NetworkConfig with conv
/// layers, each network is a conv trunk followed by its dense layers, one BasicMlp with one
/// flat parameter vector (see mlp.hpp): the trainers, checkpoints and evaluation treat it as
/// any other network. The trunk's grid comes from the environment, never from the settings, so
/// the two cannot disagree.

#include <algorithm>
#include <array>
#include <cmath>
#include <concepts>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/detail/finite.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/network_config.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

namespace detail {

/// Throws AllMaskedError unless every column of `masks` (one flat mask of `space` per column)
/// allows a choice in each component; `caller` names the call, and the sample where there are
/// several columns. Acting and the recurrent policy's step share it, so both refuse alike.
inline void require_choice_in_every_component(const ActionSpace& space,
                                              const Eigen::Ref<const MaskMatrix>& masks,
                                              const char* caller) {
    const int components = space.components();
    for (Eigen::Index b = 0; b < masks.cols(); ++b)
        for (int c = 0, first = 0; c < components; first += space.nvec[c++])
            if (!masks.col(b).segment(first, space.nvec[c]).any())
                throw AllMaskedError(masks.cols() > 1 ? std::string(caller) + " (sample " +
                                                            std::to_string(b) + ")"
                                                      : std::string(caller),
                                     components > 1 ? c : -1);
}

/// Chooses the action of column 0 of `logits` one component at a time, as a conditional mask
/// asks: `mask_of(chosen, c, part)` fills component c's entries of `allowed` (all true on
/// entry) given the choices before it, `on_empty(c)` throws when they allow nothing, and the
/// choice is the most probable allowed one (`rng` null) or drawn with `rng`. Under `use_mask`
/// the distribution reads `allowed` through `mask_column` (flat mask entries x 1); without it
/// the policy acts on its logits alone while `allowed` still receives the masks. Evaluation
/// and inference share it, so both choose as training does.
template <class T, class MaskOf, class OnEmpty>
void choose_conditional(BasicMaskedCategorical<T>& dist, const MatrixOf<T>& logits,
                        const ActionSpace& space, std::span<bool> allowed,
                        MaskMatrix& mask_column, bool use_mask, Rng* rng, std::span<int> action,
                        MaskOf& mask_of, OnEmpty&& on_empty) {
    mask_column.setConstant(true);
    dist.prepare(logits, mask_column, space.nvec);
    std::size_t offset = 0;  // component c's first flat entry, kept as c advances
    for (int c = 0; c < space.components(); offset += static_cast<std::size_t>(space.nvec[c++])) {
        const std::span<bool> part =
            allowed.subspan(offset, static_cast<std::size_t>(space.nvec[c]));
        std::fill(part.begin(), part.end(), true);
        mask_of(std::span<const int>(action.data(), static_cast<std::size_t>(c)), c, part);
        if (std::none_of(part.begin(), part.end(), [](bool b) { return b; })) on_empty(c);
        if (use_mask)
            for (int j = 0; j < space.nvec[c]; ++j)
                mask_column(static_cast<Eigen::Index>(offset) + j, 0) = part[j];
        dist.compute_component(logits, mask_column, c);
        action[c] = rng == nullptr ? dist.argmax_component(0, c)
                                   : dist.sample_component(0, c, *rng);
    }
}

}  // namespace detail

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
    /// its flat mask). With conv layers in `net`, each network reads `grid` (which must hold
    /// observation_size values) through a trunk of them; conv layers without a grid are
    /// refused (std::invalid_argument), naming both.
    BasicActorCritic(int observation_size, ActionSpace space, const NetworkConfig& net,
                     std::optional<GridShape> grid = std::nullopt)
        : actor_(network(observation_size, grid, net, net.actor_hidden,
                         space.validated().size())),
          critic_(network(observation_size, grid, net, net.critic_hidden, 1)),
          space_(std::move(space)),
          policy_head_gain_(
              static_cast<T>(checked_policy_head_gain(net.policy_head_gain, "ActorCritic"))) {}

    /// Builds both networks for `env`'s observations (its grid, when it declares one) and
    /// action space.
    template <Environment E>
    BasicActorCritic(const E& env, const NetworkConfig& net)
        : BasicActorCritic(observation_size_of(env), action_space_of(env), net,
                           grid_shape_of(env)) {}

    /// Takes trained networks (e.g. read from a checkpoint); throws std::invalid_argument when
    /// they do not fit each other or `space`.
    BasicActorCritic(Network actor, Network critic, ActionSpace space)
        : actor_(std::move(actor)), critic_(std::move(critic)), space_(std::move(space)) {
        space_.validate();
        if (actor_.input_size() != critic_.input_size() || critic_.output_size() != 1 ||
            actor_.output_size() != space_.size() ||
            actor_.trunk().input_shape() != critic_.trunk().input_shape())
            throw std::invalid_argument(
                "ActorCritic: an actor of " + std::to_string(actor_.input_size()) + " inputs and " +
                std::to_string(actor_.output_size()) + " outputs, a critic of " +
                std::to_string(critic_.input_size()) + " inputs and " +
                std::to_string(critic_.output_size()) + " outputs, and " + space_.describe() +
                " do not fit together");
    }

    /// Orthogonal initialisation with the usual PPO gains: sqrt(2) hidden (and conv kernels),
    /// NetworkConfig::policy_head_gain on the policy head (0.01 unless set; 0.01 for a pair
    /// built from trained networks), 1 on the value head.
    void init(Rng& rng);

    Network& actor() { return actor_; }
    const Network& actor() const { return actor_; }
    Network& critic() { return critic_; }
    const Network& critic() const { return critic_; }

    /// Observation size both networks expect.
    int observation_size() const { return actor_.input_size(); }
    /// The grid the networks' conv trunks read, or none when they have no trunk.
    std::optional<GridShape> grid_shape() const {
        if (actor_.trunk().empty()) return std::nullopt;
        return actor_.trunk().input_shape();
    }
    /// Throws std::invalid_argument, naming `caller`, when the policy has a conv trunk and
    /// `env` declares another grid or none (a policy without one reads any observation of
    /// its size).
    template <Environment E>
    void require_grid_of(const E& env, const std::string& caller) const {
        const std::optional<GridShape> mine = grid_shape();
        if (!mine) return;
        const std::optional<GridShape> theirs = grid_shape_of(env);
        if (theirs != mine)
            throw std::invalid_argument(
                caller + ": the policy's conv trunk reads grids of " + mine->describe() +
                "; the environment declares " +
                (theirs ? "a grid of " + theirs->describe() : std::string("no grid")));
    }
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
             bool deterministic, std::span<int> actions, Workspace& ws) const;

    /// As above with one generator drawing for the samples in column order, the scratch kept
    /// in this object.
    void act(const Eigen::Ref<const Matrix>& observations,
             const Eigen::Ref<const MaskMatrix>& masks, Rng& rng, bool deterministic,
             std::vector<int>& actions);

    /// Inference for one observation: the most probable action its mask allows (`mask`: one
    /// entry per action, true = allowed), for a Discrete space. No Eigen types and no
    /// generator; const and safe to call from several threads; after the first call on a
    /// thread (for a policy of this size) maskrl allocates nothing (on Eigen's own kernels, a
    /// product too large for Eigen's stack buffers still takes its packing buffers from the
    /// heap each call; docs/CONCEPTS.md, "Allocations"). The checks are training's: a
    /// NaN or infinite observation raises NonFiniteError, a mask that allows nothing (in any
    /// component) AllMaskedError, a size that does not fit std::invalid_argument.
    int act_greedy(std::span<const float> observation, std::span<const bool> mask) const {
        return act_one(observation, mask, nullptr, "ActorCritic::act_greedy");
    }
    /// The same for any space: one choice per component into `action` (components()), under
    /// one flat mask (entries `action_space().offset(c)` on are component c's).
    void act_greedy(std::span<const float> observation, std::span<const bool> mask,
                    std::span<int> action) const {
        act_one(observation, mask, nullptr, action, "ActorCritic::act_greedy");
    }
    /// Samples one choice per component into `action` (any space).
    void act_sampled(std::span<const float> observation, std::span<const bool> mask, Rng& rng,
                     std::span<int> action) const {
        act_one(observation, mask, &rng, action, "ActorCritic::act_sampled");
    }
    /// As act_greedy(), with the mask as a Mask<N>.
    template <int N>
    int act_greedy(std::span<const float> observation, Mask<N> mask) const {
        return act_one(observation, mask_values(mask), nullptr, "ActorCritic::act_greedy");
    }
    /// Inference for one observation, sampling the masked policy with `rng`.
    int act_sampled(std::span<const float> observation, std::span<const bool> mask,
                    Rng& rng) const {
        return act_one(observation, mask, &rng, "ActorCritic::act_sampled");
    }
    /// As act_sampled(), with the mask as a Mask<N>.
    template <int N>
    int act_sampled(std::span<const float> observation, Mask<N> mask, Rng& rng) const {
        return act_one(observation, mask_values(mask), &rng, "ActorCritic::act_sampled");
    }

    /// Inference under a conditional mask, one component at a time, as training samples:
    /// `mask_of(chosen, c, mask)` fills component c's entries (`mask`, nvec[c] of them, all
    /// true on entry) given the choices `chosen` of the components before it; the most
    /// probable allowed choice of each component goes into `action`.
    template <class MaskOf>
        requires std::invocable<MaskOf&, std::span<const int>, int, std::span<bool>>
    void act_greedy(std::span<const float> observation, MaskOf&& mask_of,
                    std::span<int> action) const {
        act_conditional(observation, mask_of, nullptr, action, "ActorCritic::act_greedy");
    }
    /// As above, each component's choice drawn from its masked distribution with `rng`.
    template <class MaskOf>
        requires std::invocable<MaskOf&, std::span<const int>, int, std::span<bool>>
    void act_sampled(std::span<const float> observation, MaskOf&& mask_of, Rng& rng,
                     std::span<int> action) const {
        act_conditional(observation, mask_of, &rng, action, "ActorCritic::act_sampled");
    }

    /// Inference with the environment's own mask, whatever its kind (a Mask<N>, a flat mask
    /// or a conditional one, asked component by component): the most probable allowed action
    /// for `observation` in `env`'s current state, into `action`. Throws
    /// std::invalid_argument when the policy was made for another observation size or action
    /// space than `env`'s.
    template <Environment E>
    void act_greedy(std::span<const float> observation, const E& env,
                    std::span<int> action) const {
        act_in(observation, env, nullptr, action, "ActorCritic::act_greedy");
    }
    /// As above, for a Discrete space: the action.
    template <Environment E>
    int act_greedy(std::span<const float> observation, const E& env) const {
        int action = 0;
        act_in(observation, env, nullptr, single(action), "ActorCritic::act_greedy");
        return action;
    }
    /// As act_greedy(observation, env, action), sampling with `rng`.
    template <Environment E>
    void act_sampled(std::span<const float> observation, const E& env, Rng& rng,
                     std::span<int> action) const {
        act_in(observation, env, &rng, action, "ActorCritic::act_sampled");
    }
    /// As above, for a Discrete space: the action.
    template <Environment E>
    int act_sampled(std::span<const float> observation, const E& env, Rng& rng) const {
        int action = 0;
        act_in(observation, env, &rng, single(action), "ActorCritic::act_sampled");
        return action;
    }

private:
    // One call's buffers for the one-observation calls.
    struct OneShot {
        Matrix observation;
        MaskMatrix mask;
        Workspace ws;
        MaskBuffer env_mask;  // act_in's mask of an environment
    };

    // This thread's OneShot for the call in progress, one per nesting level: a mask (an
    // environment's action_mask, a conditional mask) may itself ask a policy, this one or
    // another of the same type, for an action, and that call must not resize or overwrite the
    // buffers its caller is using. Allocation-free once a level has been used on the thread.
    class ScratchLease {
      public:
        ScratchLease() : level_(depth()) {
            auto& levels = pool();
            if (levels.size() <= level_) levels.push_back(std::make_unique<OneShot>());
            ++depth();
        }
        ~ScratchLease() { --depth(); }
        ScratchLease(const ScratchLease&) = delete;
        ScratchLease& operator=(const ScratchLease&) = delete;
        OneShot& get() const { return *pool()[level_]; }

      private:
        static std::size_t& depth() {
            thread_local std::size_t calls_in_progress = 0;
            return calls_in_progress;
        }
        static std::vector<std::unique_ptr<OneShot>>& pool() {
            thread_local std::vector<std::unique_ptr<OneShot>> levels;
            return levels;
        }
        std::size_t level_;
    };

    template <int N>
    static std::array<bool, N> mask_values(Mask<N> mask) {
        std::array<bool, N> values{};
        for (int a = 0; a < N; ++a) values[static_cast<std::size_t>(a)] = mask.allowed(a);
        return values;
    }

    // The one action slot of a Discrete space (refusing a space of several components).
    std::span<int> single(int& action) const {
        if (components() > 1)
            throw std::invalid_argument("ActorCritic: " + space_.describe() + " has " +
                                        std::to_string(components()) + " choices per action: "
                                        "pass a span for them");
        return {&action, 1};
    }

    int act_one(std::span<const float> observation, std::span<const bool> mask, Rng* rng,
                const char* caller) const;

    // Checks the sizes and copies `observation` (refusing a non-finite value) into `one`, the
    // mask sized and all allowed.
    void fill_one_shot(OneShot& one, std::span<const float> observation, std::span<int> action,
                       const char* caller) const {
        const auto inputs = static_cast<std::size_t>(observation_size());
        if (action.size() != static_cast<std::size_t>(components()))
            throw std::invalid_argument(std::string(caller) + ": an action of " +
                                        std::to_string(action.size()) + " choices for " +
                                        space_.describe());
        if (observation.size() != inputs)
            throw std::invalid_argument(std::string(caller) + ": got an observation of " +
                                        std::to_string(observation.size()) +
                                        " values, the policy takes " + std::to_string(inputs));
        if (one.observation.rows() != observation_size())
            one.observation.resize(observation_size(), 1);
        if (one.mask.rows() != action_count()) one.mask.resize(action_count(), 1);
        one.mask.setConstant(true);
        for (std::size_t k = 0; k < inputs; ++k) {
            if (!detail::is_finite(observation[k]))
                throw NonFiniteError(std::string(caller) + ": observation entry " +
                                     std::to_string(k) + " is not finite (NaN or infinite)");
            one.observation(static_cast<Eigen::Index>(k), 0) = static_cast<T>(observation[k]);
        }
    }

    void act_one(std::span<const float> observation, std::span<const bool> mask, Rng* rng,
                 std::span<int> action, const char* caller) const;

    template <class MaskOf>
    void act_conditional(std::span<const float> observation, MaskOf&& mask_of, Rng* rng,
                         std::span<int> action, const char* caller) const {
        require_networks();
        const ScratchLease lease;
        OneShot& one = lease.get();
        fill_one_shot(one, observation, action, caller);
        const std::span<bool> allowed(one.mask.data(), static_cast<std::size_t>(action_count()));
        detail::choose_conditional(
            one.ws.distribution, actor_.forward(one.observation, one.ws.network), space_, allowed,
            one.mask, true, rng, action, mask_of,
            [&](int c) { throw AllMaskedError(caller, components() > 1 ? c : -1); });
    }

    template <Environment E>
    void act_in(std::span<const float> observation, const E& env, Rng* rng,
                std::span<int> action, const char* caller) const {
        static_assert(mask_declared_correctly<E>());
        require_networks();
        require_grid_of(env, caller);
        if (observation_size_of(env) != observation_size() || action_space_of(env) != space_)
            throw std::invalid_argument(std::string(caller) + ": the policy takes " +
                                        std::to_string(observation_size()) +
                                        " observation values and acts in " + space_.describe() +
                                        "; the environment has " +
                                        std::to_string(observation_size_of(env)) + " and " +
                                        action_space_of(env).describe());
        if constexpr (ConditionalMaskedEnvironment<E>) {
            act_conditional(observation,
                            [&](std::span<const int> chosen, int c, std::span<bool> mask) {
                                detail::call_action_mask(env, chosen, c, mask);
                            },
                            rng, action, caller);
        } else {
            const ScratchLease lease;
            MaskBuffer& mask = lease.get().env_mask;
            if (mask.size() != static_cast<std::size_t>(action_count()))
                mask = MaskBuffer(static_cast<std::size_t>(action_count()));
            write_mask_of(env, mask);
            act_one(observation, mask, rng, action, caller);
        }
    }

    // The batch calls' checks: finite observations, a choice allowed in every component.
    void check_batch(const Eigen::Ref<const Matrix>& observations,
                     const Eigen::Ref<const MaskMatrix>& masks) const {
        require_networks();
        if (!detail::all_finite(observations))
            throw NonFiniteError("ActorCritic::act: a NaN or infinite observation value");
        if (masks.rows() == action_count() && masks.cols() == observations.cols())
            require_allowed(masks, "ActorCritic::act");
    }

    void require_networks() const {
        if (space_.nvec.empty())
            throw std::logic_error("ActorCritic: acting with a default-constructed policy (it "
                                   "has no networks)");
    }

    void require_allowed(const Eigen::Ref<const MaskMatrix>& masks, const char* caller) const {
        detail::require_choice_in_every_component(space_, masks, caller);
    }

    template <class RngOf>
    void choose(const Eigen::Ref<const Matrix>& observations,
                const Eigen::Ref<const MaskMatrix>& masks, bool deterministic,
                std::span<int> actions, Workspace& ws, RngOf&& rng_of) const {
        require_networks();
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

    // One network: dense layers on the observation, or on a conv trunk over `grid`.
    static Network network(int observation_size, const std::optional<GridShape>& grid,
                           const NetworkConfig& net, const std::vector<int>& hidden, int out) {
        if (net.conv.empty())
            return Network(layer_sizes(observation_size, hidden, out), net.activation);
        std::string layers;
        for (const ConvLayer& layer : net.conv) layers += (layers.empty() ? "" : ", ") +
                                                          layer.describe();
        if (!grid)
            throw std::invalid_argument(
                "NetworkConfig.conv has " + std::to_string(net.conv.size()) + " layer(s) (" +
                layers + "), but the environment declares no grid observation: give it "
                "`static constexpr maskrl::GridShape observation_shape{C, H, W};` or "
                "`maskrl::GridShape observation_shape() const`, or leave NetworkConfig.conv "
                "empty");
        if (grid->size() != observation_size)
            throw std::invalid_argument("ActorCritic: the grid " + grid->describe() + " holds " +
                                        std::to_string(grid->size()) + " values, the "
                                        "observation " + std::to_string(observation_size));
        BasicConvStack<T> trunk(*grid, net.conv);
        const int features = trunk.output_size();
        return Network(layer_sizes(features, hidden, out), net.activation, std::move(trunk));
    }

    Network actor_, critic_;
    ActionSpace space_;
    T policy_head_gain_ = T(0.01);  ///< NetworkConfig::policy_head_gain, for init()
    Workspace ws_;
};

template <class T>
void BasicActorCritic<T>::init(Rng& rng) {
    actor_.init_orthogonal(rng, std::sqrt(T(2)), policy_head_gain_);
    critic_.init_orthogonal(rng, std::sqrt(T(2)), T(1));
}

template <class T>
void BasicActorCritic<T>::act(const Eigen::Ref<const Matrix>& observations,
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
    check_batch(observations, masks);
    choose(observations, masks, deterministic, actions, ws,
           [&](std::size_t b) -> Rng& { return *rngs[b]; });
}

template <class T>
void BasicActorCritic<T>::act(const Eigen::Ref<const Matrix>& observations,
                              const Eigen::Ref<const MaskMatrix>& masks, Rng& rng,
                              bool deterministic, std::vector<int>& actions) {
    actions.resize(static_cast<std::size_t>(observations.cols() * components()));
    check_batch(observations, masks);
    choose(observations, masks, deterministic, actions, ws_,
           [&](std::size_t) -> Rng& { return rng; });
}

template <class T>
int BasicActorCritic<T>::act_one(std::span<const float> observation, std::span<const bool> mask,
                                 Rng* rng, const char* caller) const {
    int action = 0;
    act_one(observation, mask, rng, single(action), caller);
    return action;
}

template <class T>
void BasicActorCritic<T>::act_one(std::span<const float> observation, std::span<const bool> mask,
                                  Rng* rng, std::span<int> action, const char* caller) const {
    require_networks();
    const auto actions = static_cast<std::size_t>(action_count());
    if (mask.size() != actions)
        throw std::invalid_argument(std::string(caller) + ": got a mask of " +
                                    std::to_string(mask.size()) + " entries, the policy has " +
                                    std::to_string(actions) + " (" + space_.describe() + ")");
    const ScratchLease lease;
    OneShot& one = lease.get();
    fill_one_shot(one, observation, action, caller);
    for (std::size_t a = 0; a < actions; ++a)
        one.mask(static_cast<Eigen::Index>(a), 0) = mask[a];
    require_allowed(one.mask, caller);
    choose(one.observation, one.mask, rng == nullptr, action, one.ws,
           [&](std::size_t) -> Rng& { return *rng; });
}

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
