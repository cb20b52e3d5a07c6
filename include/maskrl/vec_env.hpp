#pragma once
/// \file
/// N copies of an environment stepped in lockstep, with automatic reset and batched
/// observation and mask matrices.

#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "maskrl/environment.hpp"
#include "maskrl/errors.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/random.hpp"
#include "maskrl/thread_team.hpp"

namespace maskrl {

/// One finished episode, as VecEnv reports it for any environment (an environment may keep a
/// richer account of its own, as the navigation task's EpisodeInfo).
struct EpisodeRecord {
    double episode_return = 0.0;  ///< sum of rewards
    long long length = 0;         ///< steps
    bool success = false;         ///< the environment's success(), false if it has none
    bool truncated = false;       ///< ended by a time limit rather than by the task
    int env_index = 0;            ///< which copy ran it
    long long invalid_actions = 0;  ///< the steps' StepResult::invalid_actions, summed
};

/// N environment copies in lockstep. When a copy's episode ends, its final observation is kept
/// in final_observations() and the copy is reset at once, so observations() always holds the
/// observation the policy acts on next.
template <Environment E>
class VecEnv {
    static_assert(mask_declared_correctly<E>());

public:
    /// Whether the copies' masks are decided one component at a time (set by the policy's
    /// choices through component_mask(); masks() then holds them once they are set).
    static constexpr bool conditional_masks = ConditionalMaskedEnvironment<E>;

    /// Takes the copies; `seed` fixes every episode's seed; `threads` > 1 steps copies in
    /// parallel on a ThreadTeam (only worth it for costly environments). Results do not depend
    /// on `threads`. A NaN or infinite observation or reward raises NonFiniteError naming the
    /// copy and the episode step.
    VecEnv(std::vector<E> envs, std::uint64_t seed, int threads = 1)
        : envs_(std::move(envs)), team_(std::make_unique<ThreadTeam>(threads)) {
        if (envs_.empty()) throw std::invalid_argument("VecEnv needs at least one environment");
        observation_size_ = observation_size_of(envs_[0]);
        space_ = action_space_of(envs_[0]);
        space_.validate();
        for (const E& e : envs_)
            if (observation_size_of(e) != observation_size_ || action_space_of(e) != space_)
                throw std::invalid_argument("VecEnv: the copies differ in observation size or "
                                            "action space");
        if (observation_size_ < 1)
            throw std::invalid_argument("VecEnv: observation size " +
                                        std::to_string(observation_size_) + ", expected >= 1");
        const int n = size();
        Rng master(seed);
        for (int i = 0; i < n; ++i) rngs_.emplace_back(master.split());
        // one guard row under every copy's observation: a write past its span lands there
        observations_.setZero(observation_size_ + 1, n);
        observations_.row(observation_size_).setConstant(detail::observation_guard_value());
        final_observations_.setZero(observation_size_, n);
        masks_.setConstant(space_.size(), n, true);
        offsets_.clear();
        for (int c = 0; c < space_.components(); ++c) offsets_.push_back(space_.offset(c));
        rewards_.setZero(n);
        terminated_.assign(n, 0);
        truncated_.assign(n, 0);
        episode_returns_.assign(n, 0.0);
        episode_lengths_.assign(n, 0);
        episode_invalid_.assign(n, 0);
        invalid_actions_.assign(n, 0);
        pending_.resize(n);
    }

    /// Number of copies.
    int size() const { return static_cast<int>(envs_.size()); }
    /// Copy i (e.g. to change its difficulty; takes effect at its next reset).
    E& env(int i) { return envs_[i]; }
    const E& env(int i) const { return envs_[i]; }

    /// Resets every copy, discarding episodes in progress.
    void reset() {
        for (int i = 0; i < size(); ++i) reset_one(i);
    }

    /// Observation values per copy.
    int observation_size() const { return observation_size_; }
    /// The copies' action space.
    const ActionSpace& action_space() const { return space_; }

    /// Applies one action per copy (`actions`: size() x components, copy i's choices at
    /// i * components); resets the copies whose episode ended.
    void step(std::span<const int> actions) {
        const std::size_t k = static_cast<std::size_t>(space_.components());
        if (actions.size() != static_cast<std::size_t>(size()) * k)
            throw std::invalid_argument("VecEnv::step: got " + std::to_string(actions.size()) +
                                        " choices for " + std::to_string(size()) +
                                        " environments of " + space_.describe());
        // every choice is checked before any copy steps: a refused call changes nothing
        for (int i = 0; i < size(); ++i)
            for (int c = 0; c < space_.components(); ++c) {
                const int choice = actions[static_cast<std::size_t>(i) * k + c];
                if (choice < 0 || choice >= space_.nvec[c])
                    throw std::invalid_argument(
                        "VecEnv::step: action " + std::to_string(choice) +
                        (space_.components() > 1 ? " (component " + std::to_string(c) + ")"
                                                 : "") +
                        " for environment " + std::to_string(i) + " is outside [0, " +
                        std::to_string(space_.nvec[c]) + ")");
            }
        team_->parallel_for(size(), [&](int i) {
            step_one(i, actions.subspan(static_cast<std::size_t>(i) * k, k));
        });
        for (int i = 0; i < size(); ++i)
            if (terminated_[i] || truncated_[i]) record_end(i);
    }

    /// Current observations: observation_size() x size().
    Eigen::Block<const Matrix> observations() const {
        return observations_.topRows(observation_size_);
    }
    /// Current masks: the flat mask (action_space().size() entries) x size().
    const MaskMatrix& masks() const { return masks_; }

    /// For environments with conditional masks: asks copy i for component c's mask given the
    /// choices `chosen` of the components before it, and writes it into masks().
    void component_mask(int i, std::span<const int> chosen, int c)
        requires conditional_masks
    {
        const Eigen::Index r0 = offsets_[c], n = space_.nvec[c];
        auto column = masks_.col(i).segment(r0, n);
        column.setConstant(true);
        detail::call_action_mask(envs_[i], chosen.first(static_cast<std::size_t>(c)), c,
                                 std::span<bool>(column.data(), static_cast<std::size_t>(n)));
        if (!column.any()) throw AllMaskedError(i, episode_lengths_[i], c);
    }
    /// Rewards of the last step.
    const Vector& rewards() const { return rewards_; }
    /// Invalid actions copy i's last step contained (its StepResult::invalid_actions).
    int invalid_actions(int i) const { return invalid_actions_[static_cast<std::size_t>(i)]; }
    /// Whether copy i's episode ended in the last step by termination / truncation.
    bool terminated(int i) const { return terminated_[i] != 0; }
    bool truncated(int i) const { return truncated_[i] != 0; }
    /// The observation an episode ended on (column i valid when copy i just ended).
    const Matrix& final_observations() const { return final_observations_; }

    /// Episodes finished since the last call, oldest first; the list is cleared.
    std::vector<EpisodeRecord> take_finished_episodes() { return std::exchange(finished_, {}); }

    /// Per-copy generator state (for checkpoints).
    std::vector<Rng>& episode_rngs() { return rngs_; }

private:
    std::span<float> observation_span(int i) {
        return {observations_.col(i).data(), static_cast<std::size_t>(observation_size_)};
    }

    std::string name_of(int i) const { return "environment " + std::to_string(i); }

    // The environment must write within its observation; the guard row catches a write of one
    // value past it (which would otherwise land in the next copy's observation, silently).
    void check_guard(int i, const char* call) {
        detail::check_observation_guard(observations_(observation_size_, i), observation_size_,
                                        call, episode_lengths_[i], [&] { return name_of(i); });
    }

    void reset_one(int i) {
        episode_returns_[i] = 0.0;
        episode_lengths_[i] = 0;
        episode_invalid_[i] = 0;
        envs_[i].reset(rngs_[i].split(), observation_span(i));
        check_guard(i, "reset()");
        check_finite(i, 0.0f);
        update_mask(i);
    }

    void step_one(int i, std::span<const int> action) {
        const StepResult r = step_of(envs_[i], action, observation_span(i));
        ++episode_lengths_[i];
        check_guard(i, "step()");
        rewards_(i) = r.reward;
        terminated_[i] = r.terminated;
        truncated_[i] = r.truncated && !r.terminated;
        episode_returns_[i] += r.reward;
        if (r.invalid_actions < 0)
            throw std::invalid_argument(name_of(i) + " reported " +
                                        std::to_string(r.invalid_actions) +
                                        " invalid actions at episode step " +
                                        std::to_string(episode_lengths_[i]) + ", expected >= 0");
        invalid_actions_[i] = r.invalid_actions;
        episode_invalid_[i] += r.invalid_actions;
        check_finite(i, r.reward);
        if (r.terminated || r.truncated) {
            final_observations_.col(i) = observations_.col(i).head(observation_size_);
            record_pending(i);
            reset_one(i);
        } else {
            update_mask(i);
        }
    }

    // The record is built before the reset (success() describes the episode just ended) but
    // appended after the parallel section, in copy order, so the list is deterministic.
    void record_pending(int i) {
        EpisodeRecord rec;
        rec.episode_return = episode_returns_[i];
        rec.length = episode_lengths_[i];
        if constexpr (ReportsSuccess<E>) rec.success = envs_[i].success();
        rec.truncated = truncated_[i] != 0;
        rec.env_index = i;
        rec.invalid_actions = episode_invalid_[i];
        pending_[i] = rec;
    }
    void record_end(int i) { finished_.push_back(pending_[i]); }

    void update_mask(int i) {
        if constexpr (StaticEnvironment<E>) {  // the compile-time path: one Mask<N> of bits
            const Mask<E::action_count> mask = action_mask_of(envs_[i]);
            require_any_allowed(mask, i, episode_lengths_[i]);
            for (int a = 0; a < E::action_count; ++a) masks_(a, i) = mask.allowed(a);
        } else if constexpr (conditional_masks) {
            masks_.col(i).setConstant(true);  // filled one component at a time when acting
        } else {
            auto column = masks_.col(i);
            write_mask_of(envs_[i], std::span<bool>(column.data(),
                                                    static_cast<std::size_t>(column.size())));
            for (int c = 0; c < space_.components(); ++c)
                if (!column.segment(offsets_[c], space_.nvec[c]).any())
                    throw AllMaskedError(i, episode_lengths_[i],
                                         space_.components() > 1 ? c : -1);
        }
    }

    void check_finite(int i, float reward) {
        detail::check_finite_step(
            std::span<const float>(observations_.col(i).data(),
                                   static_cast<std::size_t>(observation_size_)),
            reward, episode_lengths_[i], [&] { return name_of(i); });
    }

    std::vector<E> envs_;
    int observation_size_ = 0;
    ActionSpace space_;
    std::vector<Eigen::Index> offsets_;  // where each component's mask entries start
    std::unique_ptr<ThreadTeam> team_;  // steps the copies; size `threads`
    std::vector<Rng> rngs_;
    Matrix observations_;  // observation_size + 1 (the guard) x size()
    Matrix final_observations_;
    MaskMatrix masks_;
    Vector rewards_;
    std::vector<char> terminated_, truncated_;
    std::vector<double> episode_returns_;
    std::vector<long long> episode_lengths_, episode_invalid_;
    std::vector<int> invalid_actions_;  // per copy, of the last step
    std::vector<EpisodeRecord> pending_, finished_;
};

}  // namespace maskrl
