#pragma once
/// \file
/// What a PPO trainer's buffers will take, estimated from its settings before anything is
/// allocated, so that an impossible configuration (4096 copies of 2^24 steps, say) is refused
/// by name instead of ending in std::bad_alloc or in the system's out-of-memory killer.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/ppo_config.hpp"

#if __has_include(<unistd.h>) && __has_include(<sys/resource.h>)
#include <sys/resource.h>
#include <unistd.h>
#define MASKRL_HAS_POSIX_MEMORY_QUERY 1
#endif

namespace maskrl {

/// Bytes a trainer allocates, by part (doubles: a hostile setting must not overflow the sum).
struct TrainingMemory {
    double rollout = 0;       ///< the rollout buffer: observations, masks, actions, per-step values
    double networks = 0;      ///< both networks' parameters, gradients and Adam moments
    double workspaces = 0;    ///< activations of a minibatch, a collection step, a value batch
    double environments = 0;  ///< the copies (their own size) and their observation buffers

    double total() const { return rollout + networks + workspaces + environments; }
};

namespace detail {

// Parameters of an MLP from `in` through `hidden` to `out`, and the sum of its layer widths.
inline void mlp_shape(int in, const std::vector<int>& hidden, int out, double& parameters,
                      double& widths) {
    double previous = in;
    widths += in;
    for (const int h : hidden) {
        parameters += previous * h + h;
        widths += h;
        previous = h;
    }
    parameters += previous * out + out;
    widths += out;
}

inline std::string gigabytes(double bytes) {
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.3g GB", bytes / 1e9);
    return buf;
}

}  // namespace detail

/// Estimates the memory of a trainer for environments with `observation_size` values and
/// `space`, of `env_bytes` each (sizeof the environment; memory it allocates itself is not
/// counted), under `config`. The figure errs high by a little, never low by much.
inline TrainingMemory estimate_training_memory(int observation_size, const ActionSpace& space,
                                               const PpoConfig& config, double env_bytes) {
    constexpr double f = sizeof(float);
    const double obs = observation_size, flat = space.size(), k = space.components();
    const double steps = static_cast<double>(config.n_steps) * config.n_envs;
    TrainingMemory m;
    // per step: observation, mask (bytes), choices, six float series, the end marker, the
    // shuffle's index, and with per-component ratios each choice's log-probability
    const double component_floats = config.per_component_ratio && k > 1 ? k : 0;
    m.rollout = steps * (obs * f + flat + k * sizeof(int) + 6 * f + 1 + sizeof(std::int64_t) +
                         component_floats * f);
    double actor_params = 0, critic_params = 0, actor_widths = 0, critic_widths = 0;
    detail::mlp_shape(observation_size, config.network.actor_hidden, static_cast<int>(flat),
                      actor_params, actor_widths);
    detail::mlp_shape(observation_size, config.network.critic_hidden, 1, critic_params,
                      critic_widths);
    // weights, gradients, two Adam moments
    m.networks = 4 * f * (actor_params + critic_params);
    // each workspace holds about three values per unit and sample (pre-activation, output,
    // gradient); the actor's serves the minibatch and the collection step, the critic's the
    // minibatch, the value batches (512 columns) and the last observations
    const double batch = config.batch_size, copies = config.n_envs;
    const double minibatch_inputs =
        batch * (obs * f + flat + flat * f + k * sizeof(int) + 8 * f + component_floats * f);
    m.workspaces = 3 * f * (actor_widths * (batch + copies) +
                            critic_widths * (batch + 512 + 2 * copies)) +
                   minibatch_inputs;
    m.environments = copies * (env_bytes + (3 * obs + 1) * f + flat + 64);
    return m;
}

/// The shape of the GRUs of a recurrent trainer (RecurrentConfig, recurrent_policy.hpp), as
/// estimate_recurrent_training_memory needs it.
struct RecurrentShape {
    int hidden = 0;           ///< GRU units of each recurrent network
    int networks = 0;         ///< how many of actor and critic have a GRU (0 to 2)
    int sequence_length = 1;  ///< steps per training sequence
};

/// estimate_training_memory for RecurrentPpo: the MLP heads' figures, plus for each GRU its
/// parameters, gradients and Adam moments, the heads' wider first layer (they read the GRU's
/// state, not the observation), the state kept at every sequence start, and the activations of
/// a minibatch and of a collection step (8 values per unit and column: the three gates, the
/// candidate, the states before and after, and two gradients).
inline TrainingMemory estimate_recurrent_training_memory(int observation_size,
                                                         const ActionSpace& space,
                                                         const PpoConfig& config,
                                                         const RecurrentShape& gru,
                                                         double env_bytes) {
    constexpr double f = sizeof(float);
    TrainingMemory m = estimate_training_memory(observation_size, space, config, env_bytes);
    const double h = gru.hidden, obs = observation_size, g = 3 * h;
    const auto first_width = [&](const std::vector<int>& hidden, double out) {
        return hidden.empty() ? out : static_cast<double>(hidden.front());
    };
    const double head_growth =
        std::max(0.0, h - obs) * std::max(first_width(config.network.actor_hidden,
                                                      static_cast<double>(space.size())),
                                          first_width(config.network.critic_hidden, 1));
    const double parameters = g * obs + g * h + 2 * g + head_growth;
    const double copies = config.n_envs, batch = config.batch_size;
    const double sequences =
        copies * (static_cast<double>(config.n_steps) / std::max(1, gru.sequence_length) + 1);
    m.networks += gru.networks * 4 * f * parameters;
    m.workspaces += gru.networks * 8 * f * h * (batch + 2 * copies);
    m.rollout += gru.networks * f * h * (sequences + copies);
    return m;
}

/// The memory this process may use: the machine's physical memory, or the address-space limit
/// (`ulimit -v`) where that is lower; the largest double where neither can be read.
inline double usable_memory_bytes() {
    double limit = std::numeric_limits<double>::max();
#ifdef MASKRL_HAS_POSIX_MEMORY_QUERY
    const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
    if (pages > 0 && page > 0) limit = static_cast<double>(pages) * static_cast<double>(page);
    rlimit address_space{};
    if (getrlimit(RLIMIT_AS, &address_space) == 0 && address_space.rlim_cur != RLIM_INFINITY)
        limit = std::min(limit, static_cast<double>(address_space.rlim_cur));
#endif
    return limit;
}

/// Throws std::invalid_argument naming the settings when `m` exceeds `available` bytes.
inline void check_training_memory(const TrainingMemory& m, const PpoConfig& config,
                                  double available = usable_memory_bytes()) {
    if (m.total() <= available) return;
    throw std::invalid_argument(
        "PpoConfig: n_envs " + std::to_string(config.n_envs) + " x n_steps " +
        std::to_string(config.n_steps) + " with these networks needs about " +
        detail::gigabytes(m.total()) + " (rollout " + detail::gigabytes(m.rollout) +
        ", networks " + detail::gigabytes(m.networks) + ", workspaces " +
        detail::gigabytes(m.workspaces) + ", environments " + detail::gigabytes(m.environments) +
        "), more than the " + detail::gigabytes(available) + " this process may use");
}

}  // namespace maskrl
