#pragma once
// sb3-contrib's invalid-action test environments (InvalidActionEnvDiscrete, ...MultiDiscrete,
// ...MultiBinary), as a maskrl environment with run-time sizes: the observation shows a state,
// the action that repeats it earns 1, and `n_invalid` of the other mask entries, drawn anew
// each step, are masked. Episodes are cut (truncated) after `ep_length` steps.

#include <cstdint>
#include <numeric>
#include <span>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/random.hpp"

namespace maskrl::testing {

class InvalidActionEnv {
public:
    InvalidActionEnv(ActionSpace space, int n_invalid, int ep_length = 100)
        : space_(std::move(space)), n_invalid_(n_invalid), ep_length_(ep_length) {}

    /// One-hot per component; MultiBinary observes its bits, as sb3 does.
    int observation_size() const {
        return space_.kind == ActionSpace::Kind::multi_binary ? space_.components()
                                                              : space_.size();
    }
    ActionSpace action_space() const { return space_; }

    void reset(std::uint64_t seed, std::span<float> obs) {
        rng_.seed(seed);
        t_ = 0;
        choose_state();
        write(obs);
    }

    StepResult step(std::span<const int> action, std::span<float> obs) {
        bool right = true;
        for (int c = 0; c < space_.components(); ++c) right &= action[c] == state_[c];
        choose_state();
        ++t_;
        write(obs);
        return {.reward = right ? 1.0f : 0.0f, .truncated = t_ >= ep_length_};
    }

    void action_mask(std::span<bool> mask) const {
        for (int i : invalid_) mask[static_cast<std::size_t>(i)] = false;
    }

private:
    // A new state, and n_invalid mask entries other than the state's, drawn without
    // replacement (a partial Fisher-Yates shuffle).
    void choose_state() {
        state_.resize(static_cast<std::size_t>(space_.components()));
        std::vector<int> others;
        for (int c = 0; c < space_.components(); ++c) {
            state_[c] = static_cast<int>(rng_.below(static_cast<std::uint64_t>(space_.nvec[c])));
            for (int v = 0; v < space_.nvec[c]; ++v)
                if (v != state_[c]) others.push_back(space_.offset(c) + v);
        }
        invalid_.clear();
        for (int k = 0; k < n_invalid_; ++k) {
            const auto j = k + static_cast<int>(rng_.below(others.size() - k));
            std::swap(others[k], others[j]);
            invalid_.push_back(others[k]);
        }
    }

    void write(std::span<float> obs) const {
        std::fill(obs.begin(), obs.end(), 0.0f);
        for (int c = 0; c < space_.components(); ++c) {
            if (space_.kind == ActionSpace::Kind::multi_binary)
                obs[c] = static_cast<float>(state_[c]);
            else
                obs[space_.offset(c) + state_[c]] = 1.0f;
        }
    }

    ActionSpace space_;
    int n_invalid_;
    int ep_length_;
    Rng rng_;
    int t_ = 0;
    std::vector<int> state_, invalid_;
};

static_assert(DynamicEnvironment<InvalidActionEnv>);
static_assert(FlatMaskedEnvironment<InvalidActionEnv>);

}  // namespace maskrl::testing
