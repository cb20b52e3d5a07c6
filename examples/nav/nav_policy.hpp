#pragma once
// The policy of a maskrl-nav agent: an MLP actor-critic (maskrl::ActorCritic), one with memory
// (maskrl::RecurrentActorCritic, `train --policy gru`), or an actor from outside the library
// (an exported C policy called through a bridge, NavPolicy::External). Evaluation, rendering, search and export
// take either through this class; with memory, each episode's GRU state lives in a Memory slot
// that starts at zero with the episode and is carried from step to step.

#include <maskrl/checkpoint.hpp>
#include <maskrl/distribution.hpp>
#include <maskrl/matrix.hpp>
#include <maskrl/policy.hpp>
#include <maskrl/random.hpp>
#include <maskrl/recurrent_policy.hpp>

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace nav_example {

/// An MLP or a recurrent actor-critic.
class NavPolicy {
  public:
    /// The GRU states of a batch of episodes, one column ("slot") each.
    struct Memory {
        maskrl::Matrix actor, critic;
    };
    /// Scratch of act() and values(); one per thread.
    struct Workspace {
        maskrl::ActWorkspace mlp;
        maskrl::RecurrentWorkspace actor, critic;
        maskrl::MaskedCategorical distribution;
        maskrl::Matrix actor_state, critic_state;
        std::vector<std::uint8_t> no_starts;
        std::vector<unsigned char> external_mask;  ///< one column's mask for an External policy
    };

    /// An actor from outside: writes the action for one observation under its mask (nonzero:
    /// allowed), drawing from the generator unless `deterministic`. It has no critic.
    using External = std::function<int(const float* observation, const unsigned char* mask,
                                        maskrl::Rng& rng, bool deterministic)>;

    NavPolicy() = default;
    NavPolicy(maskrl::ActorCritic policy) : mlp_(std::move(policy)) {}
    NavPolicy(maskrl::RecurrentActorCritic policy) : gru_(std::move(policy)) {}
    /// `name` says what it is (kind()).
    NavPolicy(External external, std::string name)
        : external_(std::move(external)), external_name_(std::move(name)) {}

    bool recurrent() const { return gru_.has_value(); }
    /// "mlp", "gru", or an external policy's name.
    std::string kind() const { return external_ ? external_name_ : recurrent() ? "gru" : "mlp"; }
    const maskrl::ActorCritic* mlp() const { return mlp_ ? &*mlp_ : nullptr; }
    const maskrl::RecurrentActorCritic* gru() const { return gru_ ? &*gru_ : nullptr; }
    /// The action space of an MLP or recurrent policy; throws std::logic_error for an
    /// external or empty one (it records none).
    const maskrl::ActionSpace& action_space() const {
        if (mlp_) return mlp_->action_space();
        if (gru_) return gru_->action_space();
        throw std::logic_error("NavPolicy: " + kind() + " records no action space");
    }

    /// Zero memory for `slots` episodes.
    Memory memory(int slots) const {
        if (!gru_) return {};
        return {maskrl::Matrix::Zero(gru_->actor().state_size(), slots),
                maskrl::Matrix::Zero(gru_->critic().state_size(), slots)};
    }
    /// Zeroes slot i (its episode starts).
    void forget(Memory& m, int slot) const {
        if (m.actor.cols() > slot) m.actor.col(slot).setZero();
        if (m.critic.cols() > slot) m.critic.col(slot).setZero();
    }
    /// Whether values() must see every step of an episode (a critic with memory), not only
    /// the steps whose value is wanted.
    bool critic_needs_every_step() const { return gru_ && gru_->critic().recurrent(); }
    /// Whether values() can be asked (an external policy has no critic).
    bool has_critic() const { return !external_; }

    /// One action per column of `obs` under its column of `masks` (sampled from *rngs[b], or
    /// the most probable allowed one), column b belonging to memory slot slots[b], whose actor
    /// state it advances. An MLP ignores `slots` and `memory`.
    void act(const maskrl::Matrix& obs, const maskrl::MaskMatrix& masks,
             std::span<maskrl::Rng* const> rngs, bool deterministic, std::span<int> actions,
             std::span<const int> slots, Memory& memory, Workspace& ws) const {
        if (mlp_) return mlp_->act(obs, masks, rngs, deterministic, actions, ws.mlp);
        if (external_) {
            std::vector<unsigned char>& mask = ws.external_mask;
            mask.resize(static_cast<std::size_t>(masks.rows()));
            for (Eigen::Index b = 0; b < obs.cols(); ++b) {
                for (Eigen::Index a = 0; a < masks.rows(); ++a)
                    mask[static_cast<std::size_t>(a)] = masks(a, b) ? 1 : 0;
                actions[static_cast<std::size_t>(b)] =
                    external_(obs.col(b).data(), mask.data(), *rngs[static_cast<std::size_t>(b)],
                              deterministic);
            }
            return;
        }
        const maskrl::RecurrentNet& actor = gru_->actor();
        const maskrl::Matrix& logits =
            actor.forward(obs, no_starts(ws, obs.cols()), gather(memory.actor, slots, ws.actor_state),
                          ws.actor);
        if (actor.recurrent()) scatter(actor.states(ws.actor), slots, memory.actor);
        ws.distribution.compute(logits, masks, gru_->action_space().nvec);
        for (Eigen::Index b = 0; b < obs.cols(); ++b) {
            const std::span<int> choice = actions.subspan(static_cast<std::size_t>(b), 1);
            if (deterministic)
                ws.distribution.argmax(b, choice);
            else
                ws.distribution.sample(b, *rngs[static_cast<std::size_t>(b)], choice);
        }
    }

    /// The critic's values (1 x columns) for `obs`, advancing the critic state of the slots.
    const maskrl::Matrix& values(const maskrl::Matrix& obs, std::span<const int> slots,
                                 Memory& memory, Workspace& ws) const {
        if (mlp_) return mlp_->critic().forward(obs, ws.mlp.network);
        if (external_)
            throw std::logic_error("NavPolicy: " + external_name_ + " has no critic");
        const maskrl::RecurrentNet& critic = gru_->critic();
        const maskrl::Matrix& v =
            critic.forward(obs, no_starts(ws, obs.cols()),
                           gather(memory.critic, slots, ws.critic_state), ws.critic);
        if (critic.recurrent()) scatter(critic.states(ws.critic), slots, memory.critic);
        return v;
    }

    /// Writes the policy's sections (maskrl::store_policy) into `sections`.
    void store(maskrl::CheckpointSections& sections) const {
        if (mlp_)
            maskrl::store_policy(sections, *mlp_);
        else if (gru_)
            maskrl::store_policy(sections, *gru_);
        else if (external_)
            throw std::logic_error("NavPolicy: " + external_name_ + " cannot be stored");
        else
            throw std::logic_error("NavPolicy: storing an empty policy");
    }

  private:
    static std::span<const std::uint8_t> no_starts(Workspace& ws, Eigen::Index columns) {
        ws.no_starts.assign(static_cast<std::size_t>(columns), 0);
        return ws.no_starts;
    }
    static const maskrl::Matrix& gather(const maskrl::Matrix& all, std::span<const int> slots,
                                        maskrl::Matrix& out) {
        out.resize(all.rows(), static_cast<Eigen::Index>(slots.size()));
        if (all.rows() == 0) return out;
        for (std::size_t b = 0; b < slots.size(); ++b)
            out.col(static_cast<Eigen::Index>(b)) = all.col(slots[b]);
        return out;
    }
    static void scatter(const maskrl::Matrix& states, std::span<const int> slots,
                        maskrl::Matrix& all) {
        for (std::size_t b = 0; b < slots.size(); ++b)
            all.col(slots[b]) = states.col(static_cast<Eigen::Index>(b));
    }

    std::optional<maskrl::ActorCritic> mlp_;
    std::optional<maskrl::RecurrentActorCritic> gru_;
    External external_;
    std::string external_name_;
};

/// Reads the policy of a checkpoint, with or without memory, checked against the observation
/// size and the environment's whole action space `space`: its kind and every component, not
/// only the count of logits (maskrl::load_policy / load_recurrent_policy check that much). A
/// crafted file whose `space` section says MultiDiscrete([2, 3]) fits a 5-logit head, and acting
/// with it would write one choice per component into a buffer sized for one: refused here,
/// naming `origin`, before any output exists.
inline NavPolicy load_nav_policy(const maskrl::CheckpointSections& sections,
                                 const std::string& origin, int observation_size,
                                 const maskrl::ActionSpace& space) {
    NavPolicy policy =
        maskrl::holds_recurrent_policy(sections)
            ? NavPolicy(maskrl::load_recurrent_policy(sections, origin, observation_size,
                                                      space.size()))
            : NavPolicy(maskrl::load_policy(sections, origin, observation_size, space.size()));
    const maskrl::ActionSpace& got = policy.action_space();
    if (got != space)
        throw maskrl::CheckpointError(origin + " (space): the policy's action space is " +
                                      got.describe() + ", the environment's is " +
                                      space.describe());
    return policy;
}

}  // namespace nav_example
