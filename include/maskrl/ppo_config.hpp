#pragma once
/// \file
/// PPO's settings, with one table that lists every scalar field once: its name, its member,
/// its range and its meaning. The table drives validation here and, in programs that read
/// settings from files (the maskrl-nav example), reading and writing them, so a range cannot
/// differ between the two.

#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "maskrl/detail/finite.hpp"
#include "maskrl/network_config.hpp"
#include "maskrl/precision.hpp"

namespace maskrl {

/// Learning-rate schedule.
enum class LrSchedule : int {
    constant = 0,  ///< learning_rate throughout
    linear = 1,    ///< learning_rate * (1 - steps / lr_horizon), floored at 0
};

/// The allowed values of a numeric setting: from `lo` to `hi`, each end open or closed.
struct SettingRange {
    double lo = 0, hi = 0;
    bool lo_open = false, hi_open = false;
    bool integer = false;  ///< whole numbers only

    /// Whole numbers in [lo, hi].
    static constexpr SettingRange integers(double lo, double hi) {
        return {lo, hi, false, false, true};
    }
    /// Real numbers from lo to hi, each end open or closed.
    static constexpr SettingRange reals(double lo, bool lo_open, double hi, bool hi_open) {
        return {lo, hi, lo_open, hi_open, false};
    }

    /// Whether `x` is allowed (NaN never is, whatever the floating-point flags: every range's
    /// ends are finite).
    bool contains(double x) const {
        if (!detail::is_finite(x) || (integer && x != std::floor(x))) return false;
        return (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);
    }
    /// "an integer in [1, 4096]" or "(0, 1]".
    std::string describe() const {
        if (integer) return "an integer in [" + whole(lo) + ", " + whole(hi) + "]";
        return std::string(lo_open ? "(" : "[") + real(lo) + ", " + real(hi) +
               (hi_open ? ")" : "]");
    }

  private:
    static std::string whole(double x) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.0f", x);
        return buf;
    }
    static std::string real(double x) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%g", x);
        return buf;
    }
};

/// One scalar field of PpoConfig as the table lists it.
struct PpoField {
    std::string_view name;  ///< the member's name, also its key in config files and logs
    SettingRange range;     ///< allowed values (unused for true/false fields)
    std::string_view help;  ///< what it does, in one line
    /// Added after settings files existed: a file without it reads as the default.
    bool may_be_absent = false;
};

/// PPO settings; names and defaults follow stable-baselines3. Each field's meaning and range
/// are in `for_each_field` below (and `maskrl-nav train --list-settings` prints them).
struct PpoConfig {
    int n_envs = 1;
    int n_steps = 2048;
    int batch_size = 64;
    int n_epochs = 10;
    float gamma = 0.99f;
    float gae_lambda = 0.95f;
    float clip_range = 0.2f;
    std::optional<float> clip_range_vf;
    /// Weight of the entropy bonus: the loss subtracts ent_coef times the mean entropy of the
    /// (masked) distributions. Negative values make it a penalty on entropy, as the sign of
    /// Huang and Ontañón's code has it (docs/MICRORTS.md).
    float ent_coef = 0.0f;
    float vf_coef = 0.5f;
    float max_grad_norm = 0.5f;
    bool clip_grad_per_network = false;
    float learning_rate = 3e-4f;
    LrSchedule lr_schedule = LrSchedule::constant;
    long long lr_horizon = 0;
    std::optional<float> target_kl;
    bool normalize_advantage = true;
    float reward_scale = 1.0f;
    float adam_eps = 1e-5f;
    /// Reward added per invalid action an environment reports (StepResult::invalid_actions)
    /// before reward_scale; <= 0, 0 = off. Episode returns are reported without it.
    float invalid_action_penalty = 0.0f;
    /// Naive masking: actions are drawn under the mask, but the update recomputes their
    /// log-probabilities and the entropy from the unmasked logits (a biased gradient).
    bool naive_masking = false;
    /// With several action components (MultiDiscrete, MultiBinary): clip each component's
    /// probability ratio on its own and average the components' clipped surrogates, as Huang
    /// and Ontanon's MicroRTS code does, instead of clipping the ratio of the whole action
    /// (false, the usual PPO). The same update for one component.
    bool per_component_ratio = false;
    /// Normalise observations by their running mean and variance (ObservationNormalizer)
    /// before the networks see them, clipped to [-observation_clip, observation_clip].
    bool normalize_observations = false;
    float observation_clip = 10.0f;
    int env_threads = 1;
    int learner_threads = 1;
    bool flush_denormals = true;
    NetworkConfig network;  ///< actor and critic layer sizes (checked by validate())
    /// Products of both networks: fp32, or bf16 with float32 accumulation where it pays
    /// (bf16_pays(): not the one-column products of a single copy, nor small layers). Needs
    /// the oneDNN backend and a CPU with bf16 instructions (the trainer says which is missing).
    Precision precision = Precision::fp32;

    /// Calls `f(field, member)` for every scalar field, in declaration order: `field` is a
    /// PpoField, `member` a reference into `config` (const when `config` is).
    template <class Config, class F>
    requires std::is_same_v<std::remove_const_t<Config>, PpoConfig>
    static void for_each_field(Config& config, F&& f) {
        using R = SettingRange;
        constexpr double big = 1 << 24;
        f(PpoField{"n_envs", R::integers(1, 4096), "environment copies stepped in lockstep"},
          config.n_envs);
        f(PpoField{"n_steps", R::integers(1, big), "steps per copy per iteration"}, config.n_steps);
        f(PpoField{"batch_size", R::integers(2, big), "minibatch size (at most n_steps * n_envs)"},
          config.batch_size);
        f(PpoField{"n_epochs", R::integers(1, 1000), "passes over the rollout per iteration"},
          config.n_epochs);
        f(PpoField{"gamma", R::reals(0, true, 1, false), "discount factor"}, config.gamma);
        f(PpoField{"gae_lambda", R::reals(0, false, 1, false), "GAE bias/variance trade-off"},
          config.gae_lambda);
        f(PpoField{"clip_range", R::reals(0, true, 10, false), "policy ratio clip"},
          config.clip_range);
        f(PpoField{"clip_range_vf", R::reals(0, true, 1e6, false),
                   "value clip around the old value (null: off)"},
          config.clip_range_vf);
        f(PpoField{"ent_coef", R::reals(-100, false, 100, false),
                   "entropy bonus weight (negative: a penalty on entropy)"},
          config.ent_coef);
        f(PpoField{"vf_coef", R::reals(0, false, 100, false), "value loss weight"}, config.vf_coef);
        f(PpoField{"max_grad_norm", R::reals(0, true, 1e6, false), "gradient-norm clip"},
          config.max_grad_norm);
        f(PpoField{"clip_grad_per_network",
                   {},
                   "clip each network's gradient norm on its own, not the joint norm (sb3 "
                   "clips the joint norm; then a large value loss shrinks the actor's step)"},
          config.clip_grad_per_network);
        f(PpoField{"learning_rate", R::reals(0, true, 1, true),
                   "Adam step size (start of the schedule)"},
          config.learning_rate);
        f(PpoField{"lr_schedule", {}, "constant, or linear decay to 0 at lr_horizon steps"},
          config.lr_schedule);
        f(PpoField{"lr_horizon", R::integers(0, 0x1p62),
                   "linear schedule: total steps at which the rate reaches 0 (> 0 then)"},
          config.lr_horizon);
        f(PpoField{"target_kl", R::reals(0, true, 100, false),
                   "stop the epochs early past 1.5 * target_kl (null: never)"},
          config.target_kl);
        f(PpoField{"normalize_advantage", {}, "normalise advantages per minibatch"},
          config.normalize_advantage);
        f(PpoField{"reward_scale", R::reals(0, true, 1e6, false),
                   "rewards are multiplied by this before GAE (episode returns are reported "
                   "unscaled); 1 = off"},
          config.reward_scale);
        f(PpoField{"adam_eps", R::reals(0, true, 1, true), "Adam epsilon"}, config.adam_eps);
        f(PpoField{"invalid_action_penalty", R::reals(-1e6, false, 0, false),
                   "reward per invalid action the environment reports (<= 0, before "
                   "reward_scale; episode returns are reported without it); 0 = off",
                   true},
          config.invalid_action_penalty);
        f(PpoField{"naive_masking",
                   {},
                   "sample under the mask but recompute the update's log-probabilities and "
                   "entropy without it (Huang and Ontanon's naive masking); false = masked "
                   "update",
                   true},
          config.naive_masking);
        f(PpoField{"per_component_ratio",
                   {},
                   "clip each action component's probability ratio on its own and average "
                   "the components' surrogates (Huang and Ontanon's code); false = one ratio "
                   "for the whole action",
                   true},
          config.per_component_ratio);
        f(PpoField{"normalize_observations",
                   {},
                   "normalise observations by a running mean and variance (saved in "
                   "checkpoints; evaluate() takes them)",
                   true},
          config.normalize_observations);
        f(PpoField{"observation_clip", R::reals(0, true, 1e6, false),
                   "bound of normalised observations (normalize_observations)", true},
          config.observation_clip);
        f(PpoField{"env_threads", R::integers(1, 256), "threads stepping the environment copies"},
          config.env_threads);
        f(PpoField{"learner_threads", R::integers(1, 256),
                   "threads for the learner: the network products and the optimiser (a "
                   "ThreadTeam); the same bits for any value"},
          config.learner_threads);
        f(PpoField{"flush_denormals",
                   {},
                   "flush denormal floats to zero in the network and optimiser arithmetic "
                   "(x86); without it an update slows down 2 to 4 times once tiny gradients "
                   "appear"},
          config.flush_denormals);
    }

    /// Throws std::invalid_argument naming the first field out of range.
    void validate() const {
        const auto fail = [](std::string_view field, const std::string& value,
                             const std::string& expected) {
            throw std::invalid_argument("PpoConfig." + std::string(field) + " = " + value +
                                        " is out of range: expected " + expected);
        };
        for_each_field(*this, [&](const PpoField& field, const auto& member) {
            using T = std::remove_cvref_t<decltype(member)>;
            if constexpr (std::is_same_v<T, std::optional<float>>) {
                if (member && !field.range.contains(*member))
                    fail(field.name, number(*member), "null or " + field.range.describe());
            } else if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
                if (!field.range.contains(static_cast<double>(member)))
                    fail(field.name, number(member), field.range.describe());
            } else if constexpr (std::is_same_v<T, LrSchedule>) {
                if (member != LrSchedule::constant && member != LrSchedule::linear)
                    fail(field.name, number(static_cast<int>(member)), "constant or linear");
            }
        });
        if (static_cast<long long>(batch_size) > static_cast<long long>(n_steps) * n_envs)
            fail("batch_size", number(batch_size),
                 "at most n_steps * n_envs = " + number(static_cast<long long>(n_steps) * n_envs));
        if (lr_schedule == LrSchedule::linear && lr_horizon <= 0)
            fail("lr_horizon", number(lr_horizon), "> 0 with the linear schedule");
        if (precision != Precision::fp32 && precision != Precision::bf16)
            fail("precision", number(static_cast<int>(precision)), "fp32 or bf16");
        for (const auto* layers : {&network.actor_hidden, &network.critic_hidden}) {
            const char* name =
                layers == &network.actor_hidden ? "network.actor_hidden" : "network.critic_hidden";
            if (layers->size() > max_hidden_layers)
                fail(name, std::to_string(layers->size()) + " layers",
                     "at most " + std::to_string(max_hidden_layers));
            for (int s : *layers)
                if (!hidden_size_range.contains(s))
                    fail(std::string(name) + "[]", number(s), hidden_size_range.describe());
        }
        if (network.activation != Activation::relu && network.activation != Activation::tanh)
            fail("network.activation", number(static_cast<int>(network.activation)),
                 "0 (relu) or 1 (tanh)");
        if (!policy_head_gain_range.contains(network.policy_head_gain))
            fail("network.policy_head_gain", number(network.policy_head_gain),
                 policy_head_gain_range.describe());
        // the kernel against the grid is checked where the grid is known (the networks)
        if (network.conv.size() > static_cast<std::size_t>(ConvLayer::max_layers))
            fail("network.conv", std::to_string(network.conv.size()) + " layers",
                 "at most " + std::to_string(ConvLayer::max_layers));
        for (std::size_t l = 0; l < network.conv.size(); ++l) {
            const ConvLayer& layer = network.conv[l];
            const std::string name = "network.conv[" + std::to_string(l) + "]";
            if (layer.kind == ConvLayer::Kind::maxpool2) {
                if (layer.out_channels != 0)
                    fail(name + ".out_channels", number(layer.out_channels), "0 for maxpool2");
                if (layer.kernel != 0)
                    fail(name + ".kernel", number(layer.kernel), "0 for maxpool2");
                continue;
            }
            if (layer.kind != ConvLayer::Kind::conv)
                fail(name + ".kind", number(static_cast<int>(layer.kind)), "conv or maxpool2");
            if (layer.out_channels < 1 || layer.out_channels > ConvLayer::max_out_channels)
                fail(name + ".out_channels", number(layer.out_channels),
                     "1 to " + std::to_string(ConvLayer::max_out_channels));
            if (layer.kernel < 1 || layer.kernel > ConvLayer::max_kernel)
                fail(name + ".kernel", number(layer.kernel),
                     "1 to " + std::to_string(ConvLayer::max_kernel));
        }
    }

    /// Hidden layers per network, at most.
    static constexpr std::size_t max_hidden_layers = 16;
    /// Units per hidden layer.
    static constexpr SettingRange hidden_size_range = SettingRange::integers(1, 65536);
    /// NetworkConfig::policy_head_gain: positive and at most 10.
    static constexpr SettingRange policy_head_gain_range =
        SettingRange::reals(0, true, max_policy_head_gain, false);

  private:
    template <class T>
    static std::string number(T x) {
        if constexpr (std::is_integral_v<T>) {
            return std::to_string(x);
        } else {
            char buf[32];
            std::snprintf(buf, sizeof buf, "%g", static_cast<double>(x));
            return buf;
        }
    }
};

}  // namespace maskrl
