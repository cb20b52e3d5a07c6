#pragma once
/// \file
/// Recurrent actor-critic networks: an optional GRU over the observations followed by an MLP
/// head, for policies that need memory. A network keeps two flat parameter vectors (the GRU's
/// and the head's), which the optimiser, the gradient clip and checkpoints treat as any
/// network's.
///
/// A policy's memory is its *state*: one hidden vector per actor or critic GRU (none for a
/// network without one). The state is zero where an episode starts; acting on a step reads the
/// state left by the step before and returns the next one.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/detail/finite.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/gru.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// The shape of a recurrent actor-critic: each network is a GRU of `hidden` units (or none)
/// followed by an MLP head of NetworkConfig's hidden layers; training cuts every copy's rollout
/// into sequences of `sequence_length` steps.
struct RecurrentConfig {
    int hidden = 64;               ///< GRU units of each recurrent network
    bool actor_recurrent = true;   ///< whether the actor has a GRU
    bool critic_recurrent = true;  ///< whether the critic has a GRU
    int sequence_length = 16;      ///< steps per training sequence (backpropagation through time)

    /// Throws std::invalid_argument naming the field and its range.
    void validate() const {
        if (hidden < 1 || hidden > 4096)
            throw std::invalid_argument("recurrent hidden: " + std::to_string(hidden) +
                                        ", expected an integer in [1, 4096]");
        if (sequence_length < 1 || sequence_length > 65536)
            throw std::invalid_argument("recurrent sequence_length: " +
                                        std::to_string(sequence_length) +
                                        ", expected an integer in [1, 65536]");
        if (!actor_recurrent && !critic_recurrent)
            throw std::invalid_argument("recurrent: neither the actor nor the critic has a GRU "
                                        "(use Ppo for two MLPs)");
    }
};

/// Scratch of one BasicRecurrentNet pass.
template <class T>
struct BasicRecurrentWorkspace {
    BasicGruWorkspace<T> gru;
    BasicMlpWorkspace<T> head;
    MatrixOf<T> d_hidden;  ///< the head's input gradient (the GRU's output gradient)
};

/// An optional GRU then an MLP head, computing in `T`. Sequences are time-major as the GRU's:
/// column t * batch + b is step t of sequence b.
template <class T>
class BasicRecurrentNet {
  public:
    using Matrix = MatrixOf<T>;
    using Vector = VectorOf<T>;
    using Workspace = BasicRecurrentWorkspace<T>;

    BasicRecurrentNet() = default;

    /// `hidden` GRU units (0: no GRU, the head reads the observation), then a head of
    /// `head_hidden` layers with `outputs` outputs.
    BasicRecurrentNet(int inputs, int hidden, const std::vector<int>& head_hidden, int outputs,
                      Activation activation)
        : gru_(checked_units(inputs, hidden) > 0 ? BasicGru<T>(inputs, hidden)
                                                 : BasicGru<T>(1, 1)),
          head_(sizes(hidden > 0 ? hidden : inputs, head_hidden, outputs), activation),
          inputs_(inputs),
          hidden_(hidden) {
        if (inputs < 1) throw std::invalid_argument("RecurrentNet: no inputs");
        if (hidden == 0) {
            gru_.parameters().resize(0);
            gru_.gradients().resize(0);
        }
    }

    /// Takes a trained GRU and the head over its units (e.g. read from a checkpoint).
    BasicRecurrentNet(BasicGru<T> gru, BasicMlp<T> head)
        : gru_(std::move(gru)), head_(std::move(head)), inputs_(gru_.input_size()),
          hidden_(gru_.hidden_size()) {
        if (head_.input_size() != hidden_)
            throw std::invalid_argument("RecurrentNet: a head of " +
                                        std::to_string(head_.input_size()) + " inputs over " +
                                        std::to_string(hidden_) + " GRU units");
    }
    /// Takes a trained head alone (a network without memory).
    explicit BasicRecurrentNet(BasicMlp<T> head)
        : head_(std::move(head)), inputs_(head_.input_size()), hidden_(0) {
        gru_.parameters().resize(0);
        gru_.gradients().resize(0);
    }

    /// Orthogonal GRU, the head's hidden layers at gain sqrt(2), its output at `output_gain`.
    void init(Rng& rng, T output_gain);

    bool recurrent() const { return hidden_ > 0; }
    /// Entries of the state (0 without a GRU).
    int state_size() const { return hidden_; }
    int input_size() const { return inputs_; }
    int output_size() const { return head_.output_size(); }
    /// The GRU (its parameters are empty without one).
    BasicGru<T>& gru() { return gru_; }
    const BasicGru<T>& gru() const { return gru_; }
    BasicMlp<T>& head() { return head_; }
    const BasicMlp<T>& head() const { return head_; }
    /// Parameters in all.
    Eigen::Index parameter_count() const {
        return gru_.parameters().size() + head_.parameters().size();
    }

    /// Runs `initial.cols()` sequences over `input` (time-major) from the states `initial`
    /// (state_size() x batch; ignored without a GRU), restarting sequence b at step t where
    /// `starts[t * batch + b]` is set, and returns the head's outputs; states() then holds the
    /// state after each step.
    const Matrix& forward(const Eigen::Ref<const Matrix>& input, std::span<const std::uint8_t> starts,
                          const Eigen::Ref<const Matrix>& initial, Workspace& ws) const;

    /// The states after each step of the last forward() on `ws` (a GRU's outputs).
    const Matrix& states(const Workspace& ws) const { return ws.gru.outputs; }

    /// Backward after forward() on `ws`: replaces both gradient vectors with the loss's
    /// gradient for `d_output` (outputs x columns). Returns their squared norm.
    double backward(const Eigen::Ref<const Matrix>& d_output, std::span<const std::uint8_t> starts,
                    const Eigen::Ref<const Matrix>& input, Workspace& ws);

    /// Whether two networks have the same shape.
    bool same_shape(const BasicRecurrentNet& other) const {
        return inputs_ == other.inputs_ && hidden_ == other.hidden_ &&
               head_.same_shape(other.head_);
    }
    /// The shape in words: "GRU 12 -> 32 units, then dense 32 x 64 x 3 (tanh)", for messages.
    std::string describe_shape() const {
        return recurrent() ? "GRU " + std::to_string(inputs_) + " -> " + std::to_string(hidden_) +
                                 " units, then " + head_.describe_shape()
                           : head_.describe_shape();
    }

  private:
    // `hidden`, checked before any member is built (with the inputs: a GRU of -3 units would
    // be a network without one whose state has -3 rows)
    static int checked_units(int inputs, int hidden) {
        if (inputs < 1 || hidden < 0)
            throw std::invalid_argument("RecurrentNet: " + std::to_string(inputs) + " inputs and " +
                                        std::to_string(hidden) + " GRU units, expected >= 1 "
                                        "inputs and >= 0 units (0: no GRU)");
        return hidden;
    }

    static std::vector<int> sizes(int in, const std::vector<int>& hidden, int out) {
        std::vector<int> s{in};
        s.insert(s.end(), hidden.begin(), hidden.end());
        s.push_back(out);
        return s;
    }

    BasicGru<T> gru_{1, 1};
    BasicMlp<T> head_;
    int inputs_ = 0, hidden_ = 0;
};

template <class T>
auto BasicRecurrentNet<T>::forward(const Eigen::Ref<const Matrix>& input,
                                   std::span<const std::uint8_t> starts,
                                   const Eigen::Ref<const Matrix>& initial,
                                   Workspace& ws) const -> const Matrix& {
    if (!recurrent()) return head_.forward(input, ws.head);
    return head_.forward(gru_.forward(input, starts, initial, ws.gru), ws.head);
}

template <class T>
double BasicRecurrentNet<T>::backward(const Eigen::Ref<const Matrix>& d_output,
                                      std::span<const std::uint8_t> starts,
                                      const Eigen::Ref<const Matrix>& input, Workspace& ws) {
    head_.backward(d_output, ws.head, GradientMode::overwrite);
    double squared = head_.gradient_squared_norm(ws.head);
    if (recurrent()) {
        head_.input_gradient(ws.head, ws.d_hidden);
        gru_.backward(ws.d_hidden, starts, input, ws.gru, true);
        squared += static_cast<double>(gru_.gradients().squaredNorm());
    }
    return squared;
}

template <class T>
void BasicRecurrentNet<T>::init(Rng& rng, T output_gain) {
    if (recurrent()) gru_.init_orthogonal(rng);
    head_.init_orthogonal(rng, std::sqrt(T(2)), output_gain);
}

/// The memory of a recurrent policy for a batch of copies (one column each): the actor's and
/// the critic's GRU states.
template <class T>
struct BasicRecurrentState {
    MatrixOf<T> actor, critic;  ///< state_size() x copies (0 rows without a GRU)

    BasicRecurrentState() = default;
    BasicRecurrentState(int actor_size, int critic_size, int copies)
        : actor(MatrixOf<T>::Zero(actor_size, copies)),
          critic(MatrixOf<T>::Zero(critic_size, copies)) {}
    int copies() const { return static_cast<int>(actor.cols()); }
    /// Forgets copy i's memory: call it when the copy starts an episode.
    void reset(int i) {
        actor.col(i).setZero();
        critic.col(i).setZero();
    }
};

/// Scratch of BasicRecurrentActorCritic::act.
template <class T>
struct BasicRecurrentActWorkspace {
    BasicRecurrentWorkspace<T> network;
    BasicMaskedCategorical<T> distribution;
    std::vector<std::uint8_t> no_starts;  ///< one 0 per copy
};

/// A recurrent actor and critic over the same observation (RecurrentPpo trains it).
template <class T>
class BasicRecurrentActorCritic {
  public:
    using Matrix = MatrixOf<T>;
    using Network = BasicRecurrentNet<T>;
    using State = BasicRecurrentState<T>;
    using Workspace = BasicRecurrentActWorkspace<T>;

    BasicRecurrentActorCritic() = default;

    BasicRecurrentActorCritic(int observation_size, ActionSpace space, const NetworkConfig& net,
                              const RecurrentConfig& rec)
        : actor_(observation_size, rec.actor_recurrent ? rec.hidden : 0, net.actor_hidden,
                 space.validated().size(), net.activation),
          critic_(observation_size, rec.critic_recurrent ? rec.hidden : 0, net.critic_hidden, 1,
                  net.activation),
          space_(std::move(space)),
          policy_head_gain_(static_cast<T>(
              checked_policy_head_gain(net.policy_head_gain, "RecurrentActorCritic"))) {
        rec.validate();
        if (!net.conv.empty())
            throw std::invalid_argument("RecurrentActorCritic: NetworkConfig.conv has " +
                                        std::to_string(net.conv.size()) + " layer(s); conv "
                                        "trunks are for the feed-forward policy (Ppo), not "
                                        "behind a GRU: leave NetworkConfig.conv empty");
    }

    /// Takes trained networks; throws std::invalid_argument when they do not fit together.
    BasicRecurrentActorCritic(Network actor, Network critic, ActionSpace space)
        : actor_(std::move(actor)), critic_(std::move(critic)), space_(std::move(space)) {
        space_.validate();
        if (actor_.input_size() != critic_.input_size() || critic_.output_size() != 1 ||
            actor_.output_size() != space_.size())
            throw std::invalid_argument("RecurrentActorCritic: an actor of " +
                                        std::to_string(actor_.input_size()) + " inputs and " +
                                        std::to_string(actor_.output_size()) + " outputs, a "
                                        "critic of " + std::to_string(critic_.input_size()) +
                                        " inputs and " + std::to_string(critic_.output_size()) +
                                        " outputs, and " + space_.describe() +
                                        " do not fit together");
    }

    /// Orthogonal initialisation with PPO's gains: NetworkConfig::policy_head_gain on the
    /// policy head (0.01 unless set; 0.01 for a pair built from trained networks), 1 on the
    /// value head.
    void init(Rng& rng);

    Network& actor() { return actor_; }
    const Network& actor() const { return actor_; }
    Network& critic() { return critic_; }
    const Network& critic() const { return critic_; }
    const ActionSpace& action_space() const { return space_; }
    int observation_size() const { return actor_.input_size(); }
    int components() const { return space_.components(); }

    /// A zero state for `copies` copies, each about to start an episode.
    State initial_state(int copies) const {
        return State(actor_.state_size(), critic_.state_size(), copies);
    }

    /// One step for every copy (reset() a copy's state where its episode starts): chooses each
    /// copy's action under its column of `masks` (the most probable allowed one when
    /// `deterministic`, else drawn from `*rng` in column order) into `actions` (copies x
    /// components), and advances the actor's state. The critic's state is the trainer's.
    void act(const Eigen::Ref<const Matrix>& observations, const Eigen::Ref<const MaskMatrix>& masks,
             State& state, Rng* rng, bool deterministic, std::span<int> actions,
             Workspace& ws) const;

  private:
    Network actor_, critic_;
    ActionSpace space_;
    T policy_head_gain_ = T(0.01);  ///< NetworkConfig::policy_head_gain, for init()
};

template <class T>
void BasicRecurrentActorCritic<T>::act(const Eigen::Ref<const Matrix>& observations,
                                       const Eigen::Ref<const MaskMatrix>& masks, State& state,
                                       Rng* rng, bool deterministic, std::span<int> actions,
                                       Workspace& ws) const {
    if (space_.nvec.empty())
        throw std::logic_error("RecurrentActorCritic::act: a default-constructed policy (it "
                               "has no networks)");
    const auto copies = static_cast<std::size_t>(state.copies());
    const auto k = static_cast<std::size_t>(components());
    if (observations.cols() != state.copies() || masks.cols() != state.copies() ||
        actions.size() != copies * k || (!deterministic && rng == nullptr))
        throw std::invalid_argument(
            "RecurrentActorCritic::act: " + std::to_string(observations.cols()) +
            " observations, " + std::to_string(masks.cols()) + " masks, a state of " +
            std::to_string(copies) + " copies and " + std::to_string(actions.size()) +
            " action slots do not fit");
    if (!detail::all_finite(observations))
        throw NonFiniteError("RecurrentActorCritic::act: a NaN or infinite observation value");
    // every refusal comes before the state moves on, so a refused step leaves the memory
    // as it was
    if (masks.rows() != space_.size())
        throw std::invalid_argument("RecurrentActorCritic::act: masks of " +
                                    std::to_string(masks.rows()) + " entries, the policy has " +
                                    std::to_string(space_.size()) + " (" + space_.describe() +
                                    ")");
    detail::require_choice_in_every_component(space_, masks, "RecurrentActorCritic::act");
    ws.no_starts.assign(copies, 0);
    const Matrix& logits = actor_.forward(observations, ws.no_starts, state.actor, ws.network);
    ws.distribution.compute(logits, masks, space_.nvec);
    if (actor_.recurrent()) state.actor = actor_.states(ws.network);
    for (std::size_t b = 0; b < copies; ++b) {
        const std::span<int> choices = actions.subspan(b * k, k);
        if (deterministic)
            ws.distribution.argmax(static_cast<Eigen::Index>(b), choices);
        else
            ws.distribution.sample(static_cast<Eigen::Index>(b), *rng, choices);
    }
}

template <class T>
void BasicRecurrentActorCritic<T>::init(Rng& rng) {
    actor_.init(rng, policy_head_gain_);
    critic_.init(rng, T(1));
}

using RecurrentNet = BasicRecurrentNet<float>;
using RecurrentActorCritic = BasicRecurrentActorCritic<float>;
using RecurrentState = BasicRecurrentState<float>;
using RecurrentActWorkspace = BasicRecurrentActWorkspace<float>;
using RecurrentWorkspace = BasicRecurrentWorkspace<float>;

/// evaluate() for a recurrent policy: the actor's state starts at zero with every episode and
/// is carried from step to step.
template <Environment E>
EvaluationResult evaluate(const RecurrentActorCritic& policy, E env,
                          const EvaluateOptions& options = {}) {
    detail::check_evaluation(policy.observation_size(), policy.action_space(), env, options);
    Matrix state = Matrix::Zero(policy.actor().state_size(), 1);
    RecurrentWorkspace ws;
    const std::uint8_t no_start = 0;
    return detail::run_evaluation(
        env, options,
        [&](const Matrix& obs) -> const Matrix& {
            const Matrix& logits = policy.actor().forward(obs, {&no_start, 1}, state, ws);
            if (policy.actor().recurrent()) state = policy.actor().states(ws);
            return logits;
        },
        [&] { state.setZero(); });
}

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that uses them.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template class BasicRecurrentNet<float>;
extern template class BasicRecurrentActorCritic<float>;
#endif

}  // namespace maskrl
