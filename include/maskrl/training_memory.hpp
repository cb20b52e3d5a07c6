#pragma once
/// \file
/// What a PPO trainer's buffers will take, estimated from its settings before anything is
/// allocated, so that an impossible configuration (4096 copies of 2^24 steps, say) is refused
/// by name instead of ending in std::bad_alloc or in the system's out-of-memory killer.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "maskrl/action_space.hpp"
#include "maskrl/conv.hpp"
#include "maskrl/detail/memory.hpp"
#include "maskrl/grid_shape.hpp"
#include "maskrl/ppo_config.hpp"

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

// A conv trunk of `layers` on `grid` (NetworkConfig::conv, one per network): its parameters,
// the values of its grids per sample (input, each layer's output), the values it passes to the
// dense layers, and per layer what one im2col group takes per sample (its columns and planes)
// and the most samples a group holds (BasicConvStack::group_budget). An empty trunk, or one
// that does not fit its grid (the network's constructor names the layer), counts nothing.
struct TrunkShape {
    // per sample: the layers' inputs (what a forward pass keeps), the inputs past the first
    // (their gradients, in a training pass), a pool's choices (int32 each)
    double parameters = 0, inputs = 0, later_inputs = 0, pool_choices = 0, output = 0;
    struct Group {
        double columns = 0, planes = 0, samples = 1;  // per sample; samples a group holds
    };
    std::vector<Group> groups;  // per conv layer

    // Values of one workspace's im2col buffers (columns and planes, and in a training pass the
    // columns' gradient) for batches of `batch` samples: the largest layer's.
    double group_values(double batch, bool training) const {
        double most = 0;
        for (const Group& g : groups)
            most = std::max(most, (g.columns * (training ? 2 : 1) + g.planes) *
                                      std::min(batch, g.samples));
        return most;
    }
};

inline TrunkShape trunk_shape(const std::optional<GridShape>& grid,
                              const std::vector<ConvLayer>& layers) {
    TrunkShape t;
    if (!grid || layers.empty()) return t;
    GridShape in = *grid;
    bool first = true;
    for (const ConvLayer& layer : layers) {
        t.inputs += static_cast<double>(in.size());
        if (!first) t.later_inputs += static_cast<double>(in.size());
        first = false;
        GridShape out;
        try {
            out = conv_output_shape(in, layer);
        } catch (const std::invalid_argument&) {
            return {};
        }
        if (layer.kind == ConvLayer::Kind::conv) {
            const double patch = static_cast<double>(in.channels) * layer.kernel * layer.kernel;
            const double cells = static_cast<double>(out.height) * out.width;
            t.parameters += out.channels * (patch + 1);
            const double budget = static_cast<double>(BasicConvStack<float>::group_budget);
            t.groups.push_back({cells * patch, cells * out.channels,
                                std::max(1.0, std::floor(budget / (patch * cells)))});
        }
        if (layer.kind == ConvLayer::Kind::maxpool2) t.pool_choices += static_cast<double>(out.size());
        in = out;
    }
    t.output = static_cast<double>(in.size());
    return t;
}

}  // namespace detail

/// Estimates the memory of a trainer for environments with `observation_size` values and
/// `space`, of `env_bytes` each (sizeof the environment; memory it allocates itself is not
/// counted), under `config`; with the observation's `grid` (grid_shape_of), the conv trunks of
/// config.network.conv too. The figure errs high by a little, never low by much.
inline TrainingMemory estimate_training_memory(int observation_size, const ActionSpace& space,
                                               const PpoConfig& config, double env_bytes,
                                               const std::optional<GridShape>& grid = {}) {
    constexpr double f = sizeof(float);
    const double obs = observation_size, flat = space.size(), k = space.components();
    const double steps = static_cast<double>(config.n_steps) * config.n_envs;
    TrainingMemory m;
    // per step: observation, mask (bytes), choices, six float series, the end marker, the
    // shuffle's index, and with per-component ratios each choice's log-probability
    const double component_floats = config.per_component_ratio && k > 1 ? k : 0;
    m.rollout = steps * (obs * f + flat + k * sizeof(int) + 6 * f + 1 + sizeof(std::int64_t) +
                         component_floats * f);
    // each network's trunk (none without a grid) adds its parameters, and the dense layers
    // read its output
    const detail::TrunkShape trunk = detail::trunk_shape(grid, config.network.conv);
    const int dense_inputs = trunk.output > 0 ? static_cast<int>(trunk.output) : observation_size;
    double actor_params = trunk.parameters, critic_params = trunk.parameters;
    // (a trunk's output, the dense layers' input, is counted with the trunk below)
    double actor_widths = -trunk.output, critic_widths = -trunk.output;
    detail::mlp_shape(dense_inputs, config.network.actor_hidden, static_cast<int>(flat),
                      actor_params, actor_widths);
    detail::mlp_shape(dense_inputs, config.network.critic_hidden, 1, critic_params,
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
    // a trunk's workspaces (actor: minibatch, step; critic: minibatch, value batches, last
    // observations) keep each layer's input, a pool's choices and the output per sample, the
    // two minibatches also the gradients of the later inputs and of the output; each has its
    // im2col buffers
    const double forward = trunk.inputs + trunk.pool_choices + trunk.output;
    const double training = trunk.later_inputs + trunk.output;
    m.workspaces += f * (forward * (2 * batch + 512 + 3 * copies) + training * 2 * batch);
    m.workspaces += f * (2 * trunk.group_values(batch, true) + trunk.group_values(copies, false) +
                         trunk.group_values(512, false) + trunk.group_values(copies, false));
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
