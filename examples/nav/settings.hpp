#pragma once
// Training settings of maskrl-nav: the two presets, JSON overrides with strict validation, and
// the JSON record of every setting actually used.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <maskrl/envs/nav/learner.hpp>
#include <maskrl/envs/nav/map.hpp>
#include <maskrl/envs/nav/masks.hpp>
#include <maskrl/envs/nav/reward.hpp>
#include <maskrl/envs/nav/robot.hpp>
#include <maskrl/ppo_config.hpp>
#include <maskrl/recurrent_policy.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <type_traits>
#include <vector>

#include "physics_model.hpp"

namespace nav_example {

using maskrl::envs::nav::Difficulty;
using maskrl::envs::nav::MapKind;
using maskrl::envs::nav::MaskKind;
using nlohmann::json;

/// A bad setting: the message names the source, the key, the value and what was expected.
class SettingsError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

/// How the learning rate moves through the curriculum.
enum class LrPlan {
    constant,   ///< learning_rate throughout
    linear,     ///< linear decay to 0 over the whole curriculum
    per_stage,  ///< the authors' sawtooth: within the stage ending at total step E, lr (1 - t/E)
};

/// The periodic evaluation of `maskrl-nav train --eval-every` (periodic_eval.hpp).
struct PeriodicEvalSettings {
    long long every = 0;             ///< steps between evaluations (0: none)
    std::uint64_t seed = 4'000'037;  ///< the maps' seed: not a training seed, not the protocol's
    int maps_per_set = 10;           ///< maps per set of the protocol's 6 (60 maps)
};

/// The policy's kind: two MLPs (Maskable PPO), or a GRU in front of them (recurrent Maskable
/// PPO, maskrl::RecurrentPpo).
enum class PolicyKind { mlp, gru };

inline std::string to_string(PolicyKind k) { return k == PolicyKind::gru ? "gru" : "mlp"; }
inline std::optional<PolicyKind> parse_policy_kind(std::string_view name) {
    if (name == "mlp") return PolicyKind::mlp;
    if (name == "gru") return PolicyKind::gru;
    return std::nullopt;
}

/// The most simulator steps per decision a setting may ask for.
inline constexpr int max_decision_steps = 64;

/// Everything `maskrl-nav train` uses.
struct TrainSettings {
    std::string preset = "quick";
    MaskKind mask = MaskKind::advanced;
    std::uint64_t seed = 1;
    maskrl::PpoConfig ppo;
    LrPlan lr_plan = LrPlan::per_stage;
    std::vector<maskrl::envs::nav::CurriculumStage> curriculum;
    bool sonar_noise = true;
    maskrl::envs::nav::RewardWeights reward = maskrl::envs::nav::RewardWeights::training();
    int rolling_window = 100;  ///< episodes in the rolling success / reward / length means
    PeriodicEvalSettings periodic_eval;
    /// Simulator steps per decision (NavConfig::decision_steps; 1: the authors').
    int decision_steps = 1;
    /// The stall escape on top of the mask (NavConfig::stall_escape; off: the paper's masks).
    bool stall_escape = false;
    /// The stall escape the agent acts with outside training (eval, render, search, export and
    /// the periodic evaluation); unset: as in training (`stall_escape`).
    std::optional<bool> eval_stall_escape;
    /// How the kinematic model resolves a blocked motion (NavConfig::contact; "axes" in runs
    /// from before the setting).
    maskrl::envs::nav::ContactModel contact = maskrl::envs::nav::ContactModel::axes;
    /// The robot model: kinematic (with `contact`) or ode ("kinematic" in runs from before the
    /// setting).
    PhysicsModel physics = PhysicsModel::kinematic;
    /// MLPs, or a GRU in front of them (its shape in `gru`; the heads are ppo.network's).
    PolicyKind policy = PolicyKind::mlp;
    maskrl::RecurrentConfig gru;

    /// Whether the agent acts with the stall escape outside training.
    bool acting_stall_escape() const { return eval_stall_escape.value_or(stall_escape); }

    long long total_steps() const {
        long long n = 0;
        for (const auto& s : curriculum) n += s.steps;
        return n;
    }
};

inline std::string to_string(LrPlan p) {
    return p == LrPlan::constant ? "constant" : p == LrPlan::linear ? "linear" : "per-stage";
}

/// The first total step count at or past which stage k (from 0) is done.
inline long long stage_end(const TrainSettings& s, std::size_t k) {
    long long end = 0;
    for (std::size_t i = 0; i <= k && i < s.curriculum.size(); ++i) end += s.curriculum[i].steps;
    return end;
}

/// The learning-rate schedule as PpoConfig expresses it, for the training of stage k: this
/// and lr_horizon() are the only place where `lr_plan` becomes a schedule.
inline maskrl::LrSchedule lr_schedule(const TrainSettings& s) {
    return s.lr_plan == LrPlan::constant ? maskrl::LrSchedule::constant
                                         : maskrl::LrSchedule::linear;
}
/// The schedule's horizon during stage k: the curriculum's end, or with the per-stage plan the
/// stage's own end (the rate falls to 0 at each stage's end, then starts again).
inline long long lr_horizon(const TrainSettings& s, std::size_t k) {
    return s.lr_plan == LrPlan::per_stage ? stage_end(s, k) : std::max(1LL, s.total_steps());
}

/// Rounds `steps` down to whole rollouts of `rollout` steps, at least one.
inline long long whole_rollouts(long long steps, long long rollout) {
    return std::max(rollout, steps / rollout * rollout);
}

/// The authors' protocol: their curriculum, MaskablePPO settings and networks, one environment.
inline TrainSettings paper_preset() {
    TrainSettings s;
    s.preset = "paper";
    s.ppo = maskrl::envs::nav::paper_learner(maskrl::envs::nav::training_curriculum_steps);
    // the paper's networks are large enough for every core to pay (the result is the same)
    s.ppo.learner_threads =
        static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
    s.lr_plan = LrPlan::per_stage;
    s.curriculum.assign(maskrl::envs::nav::training_curriculum.begin(),
                        maskrl::envs::nav::training_curriculum.end());
    return s;
}

/// Ours: the authors' curriculum scaled to 0.25 M steps, each stage rounded down to whole
/// rollouts of 8 192 steps (221 184 steps in all), 16 environment copies, small networks and
/// large minibatches, and a collision weight of 10 instead of 100 in the training reward
/// (docs/RESULTS.md shows why: in our simulator the authors' weight makes PPO stop moving).
inline TrainSettings quick_preset() {
    TrainSettings s;
    s.preset = "quick";
    s.ppo.n_envs = 16;
    s.ppo.n_steps = 512;
    s.ppo.batch_size = 1024;
    s.ppo.n_epochs = 4;
    s.ppo.gamma = 0.999f;
    s.ppo.gae_lambda = 0.95f;
    s.ppo.ent_coef = 0.001f;
    s.ppo.learning_rate = 3e-4f;
    s.ppo.network = {{128, 128}, {128, 128}, maskrl::Activation::tanh};
    s.reward.collision = 10.0;
    s.lr_plan = LrPlan::linear;
    s.curriculum.assign(maskrl::envs::nav::training_curriculum.begin(),
                        maskrl::envs::nav::training_curriculum.end());
    const long long rollout = static_cast<long long>(s.ppo.n_steps) * s.ppo.n_envs;
    for (auto& stage : s.curriculum)
        stage.steps = whole_rollouts(
            stage.steps * 250'000 / maskrl::envs::nav::training_curriculum_steps, rollout);
    return s;
}

/// Scales every stage so that the curriculum totals `steps` (each stage at least one update).
inline void scale_curriculum(TrainSettings& s, long long steps) {
    const double factor = static_cast<double>(steps) / static_cast<double>(s.total_steps());
    const long long rollout = static_cast<long long>(s.ppo.n_steps) * s.ppo.n_envs;
    for (auto& stage : s.curriculum)
        stage.steps = whole_rollouts(std::llround(stage.steps * factor), rollout);
}

/// Ours, the agent that beats the paper (docs/RESULTS.md, issue 15): the quick preset's learner
/// with a decision every 4 simulator steps, actor and critic of 256 x 256 units, the curriculum
/// scaled to 1 M decisions, and the stall escape outside training (not while training).
inline TrainSettings tuned_preset() {
    TrainSettings s = quick_preset();
    s.preset = "tuned";
    s.decision_steps = 4;
    s.ppo.network.actor_hidden = {256, 256};
    s.ppo.network.critic_hidden = {256, 256};
    scale_curriculum(s, 1'000'000);
    s.eval_stall_escape = true;
    return s;
}

/// The names preset_by_name() knows, for messages.
inline constexpr const char* preset_names = "quick, paper or tuned";

/// The limits of recurrent training (in float32, in one process; RecurrentPpo also runs on
/// one thread): throws SettingsError naming the setting that breaks one. Checked by
/// `maskrl-nav train` before it takes the folder, and by train() for its other callers.
inline void check_gru_limits(const TrainSettings& s, bool under_mpirun) {
    if (s.policy != PolicyKind::gru) return;
    if (s.ppo.precision != maskrl::Precision::fp32)
        throw SettingsError("--precision bf16: a GRU policy trains in fp32");
    if (under_mpirun)
        throw SettingsError("--policy gru: recurrent training runs in one process, not under "
                            "mpirun");
}

/// The preset of that name, or nullopt.
inline std::optional<TrainSettings> preset_by_name(const std::string& name) {
    if (name == "paper") return paper_preset();
    if (name == "quick") return quick_preset();
    if (name == "tuned") return tuned_preset();
    return std::nullopt;
}

namespace detail {

inline std::string mask_names() { return "none, simple or advanced"; }

/// Strict reader over one JSON object: every key must be consumed, types and ranges checked.
class ObjectReader {
  public:
    ObjectReader(const json& j, std::string path, std::string origin)
        : j_(j), path_(std::move(path)), origin_(std::move(origin)) {
        if (!j_.is_object()) fail(path_.empty() ? "the top level" : path_, "an object", j_);
    }

    bool has(const std::string& key) const { return j_.contains(key); }

    template <class F>
    void visit(const std::string& key, F&& f) {
        if (!j_.contains(key)) return;
        seen_.insert(key);
        f(j_.at(key), name(key));
    }

    /// A whole number in `range` (whose ends must fit a long long).
    void integer(const std::string& key, const maskrl::SettingRange& range, auto& out) {
        visit(key, [&](const json& v, const std::string& n) {
            if (!v.is_number_integer()) fail(n, "an integer", v);
            if (v.is_number_unsigned() &&
                v.get<std::uint64_t>() > static_cast<std::uint64_t>(range.hi))
                fail(n, range.describe(), v);
            const long long x = v.get<long long>();
            if (!range.contains(static_cast<double>(x))) fail(n, range.describe(), v);
            out = static_cast<std::remove_reference_t<decltype(out)>>(x);
        });
    }

    /// A number in `range`, stored as a float.
    void number(const std::string& key, const maskrl::SettingRange& range, float& out) {
        visit(key, [&](const json& v, const std::string& n) {
            if (!v.is_number()) fail(n, "a number", v);
            const double x = v.get<double>();
            // the float it is stored as must be in range too (1e-50 is above 0, 1e-50f is not)
            if (!range.contains(x) || !range.contains(static_cast<float>(x)))
                fail(n, range.describe(), v);
            out = static_cast<float>(x);
        });
    }

    /// null (off) or a number in `range`.
    void optional_number(const std::string& key, const maskrl::SettingRange& range,
                         std::optional<float>& out) {
        visit(key, [&](const json& v, const std::string& n) {
            if (v.is_null()) {
                out.reset();
                return;
            }
            if (!v.is_number() || !range.contains(v.get<double>()) ||
                !range.contains(v.get<float>()))
                fail(n, "null or a number in " + range.describe(), v);
            out = v.get<float>();
        });
    }

    void boolean(const std::string& key, bool& out) {
        visit(key, [&](const json& v, const std::string& n) {
            if (!v.is_boolean()) fail(n, "true or false", v);
            out = v.get<bool>();
        });
    }

    void string(const std::string& key, std::string& out) {
        visit(key, [&](const json& v, const std::string& n) {
            if (!v.is_string()) fail(n, "a string", v);
            out = v.get<std::string>();
        });
    }

    /// Errors on any key that no reader consumed.
    void finish() const {
        for (const auto& [key, value] : j_.items())
            if (!seen_.count(key))
                throw SettingsError(origin_ + ": unknown key '" + cut(name(key)) + "'");
    }

    [[noreturn]] void fail(const std::string& key, const std::string& expected,
                           const json& got) const {
        throw SettingsError(origin_ + ": '" + cut(key) + "' = " + cut(got.dump()) +
                            ", expected " + expected);
    }

    /// A huge key or value is cut in messages, not echoed whole.
    static std::string cut(const std::string& text) {
        return text.size() > 80 ? text.substr(0, 77) + "..." : text;
    }

    std::string name(const std::string& key) const {
        return path_.empty() ? key : path_ + "." + key;
    }
    const std::string& origin() const { return origin_; }

  private:
    const json& j_;
    std::string path_, origin_;
    std::set<std::string> seen_;
};

/// Hidden layer sizes, in PpoConfig's limits.
inline std::vector<int> read_layers(const json& v, const std::string& n, ObjectReader& r) {
    const auto& sizes = maskrl::PpoConfig::hidden_size_range;
    if (!v.is_array() || v.size() > maskrl::PpoConfig::max_hidden_layers)
        r.fail(n,
               "a list of 0 to " + std::to_string(maskrl::PpoConfig::max_hidden_layers) +
                   " layer sizes",
               v);
    std::vector<int> out;
    for (const auto& x : v) {
        if (!x.is_number_integer() || !sizes.contains(x.get<double>()))
            r.fail(n, "layer sizes, each " + sizes.describe(), v);
        out.push_back(x.get<int>());
    }
    return out;
}

}  // namespace detail

/// PpoConfig fields that `lr_plan` sets (lr_schedule(), lr_horizon()); config files do not
/// carry them.
inline bool owned_by_lr_plan(std::string_view field) {
    return field == "lr_schedule" || field == "lr_horizon";
}

/// Whether `id` is a run id as train.hpp's run_id_of_settings makes them: 16 lowercase
/// hexadecimal digits.
inline bool valid_run_id(std::string_view id) {
    return id.size() == 16 && std::all_of(id.begin(), id.end(), [](char c) {
               return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
           });
}

/// Applies the JSON object `j` (from `origin`, e.g. a file name) on top of `s`.
inline void apply_json(const json& j, const std::string& origin, TrainSettings& s) {
    detail::ObjectReader top(j, "", origin);
    top.visit("preset", [&](const json& v, const std::string& n) {  // a label of the record
        if (!v.is_string() || !preset_by_name(v.get<std::string>()))
            top.fail(n, preset_names, v);
        s.preset = v.get<std::string>();
    });
    // config.json's label of the run that wrote it: read back as a config, it is checked
    // and dropped (a run's id comes from its settings)
    top.visit("run_id", [&](const json& v, const std::string& n) {
        if (!v.is_string() || !valid_run_id(v.get<std::string>()))
            top.fail(n, "16 hexadecimal digits", v);
    });
    top.visit("mask", [&](const json& v, const std::string& n) {
        const auto kind =
            v.is_string() ? maskrl::envs::nav::parse_mask_kind(v.get<std::string>()) : std::nullopt;
        if (!kind) top.fail(n, detail::mask_names(), v);
        s.mask = *kind;
    });
    top.visit("seed", [&](const json& v, const std::string& n) {
        if (!v.is_number_integer() ||
            (v.is_number_integer() && !v.is_number_unsigned() && v.get<long long>() < 0))
            top.fail(n, "an integer in [0, 2^64)", v);
        s.seed = v.get<std::uint64_t>();
    });
    top.boolean("sonar_noise", s.sonar_noise);
    top.boolean("stall_escape", s.stall_escape);
    top.visit("eval_stall_escape", [&](const json& v, const std::string& n) {
        if (!v.is_null() && !v.is_boolean()) top.fail(n, "true, false or null (as in training)", v);
        s.eval_stall_escape = v.is_null() ? std::nullopt : std::optional<bool>(v.get<bool>());
    });
    top.visit("contact", [&](const json& v, const std::string& n) {
        const auto model = v.is_string()
                               ? maskrl::envs::nav::parse_contact_model(v.get<std::string>())
                               : std::nullopt;
        if (!model) top.fail(n, "axes or rigid", v);
        s.contact = *model;
    });
    top.visit("physics", [&](const json& v, const std::string& n) {
        const auto model = v.is_string() ? parse_physics_name(v.get<std::string>()) : std::nullopt;
        if (!model) top.fail(n, "kinematic or ode", v);
        s.physics = *model;
    });
    top.integer("rolling_window", maskrl::SettingRange::integers(1, 100000), s.rolling_window);
    top.integer("decision_steps", maskrl::SettingRange::integers(1, max_decision_steps),
                s.decision_steps);
    top.visit("reward", [&](const json& v, const std::string& n) {
        detail::ObjectReader r(v, n, origin);
        auto weight = [&](const char* key, double& out) {
            float w = static_cast<float>(out);
            r.number(key, maskrl::SettingRange::reals(-1e6, false, 1e6, false), w);
            out = w;
        };
        weight("distance", s.reward.distance);
        weight("angle", s.reward.angle);
        weight("sensors", s.reward.sensors);
        weight("reach", s.reward.reach);
        weight("collision", s.reward.collision);
        weight("step_cost", s.reward.step_cost);
        weight("progress", s.reward.progress);
        r.finish();
    });
    top.visit("periodic_eval", [&](const json& v, const std::string& n) {
        detail::ObjectReader r(v, n, origin);
        using R = maskrl::SettingRange;
        r.integer("every", R::integers(0, 0x1p40), s.periodic_eval.every);
        r.visit("seed", [&](const json& x, const std::string& k) {
            if (!x.is_number_unsigned()) r.fail(k, "an integer in [0, 2^64)", x);
            s.periodic_eval.seed = x.get<std::uint64_t>();
        });
        r.integer("maps_per_set", R::integers(1, 1000), s.periodic_eval.maps_per_set);
        r.finish();
    });
    top.visit("policy", [&](const json& v, const std::string& n) {
        const auto kind = v.is_string() ? parse_policy_kind(v.get<std::string>()) : std::nullopt;
        if (!kind) top.fail(n, "mlp or gru", v);
        s.policy = *kind;
    });
    top.visit("gru", [&](const json& v, const std::string& n) {
        detail::ObjectReader r(v, n, origin);
        using R = maskrl::SettingRange;
        r.integer("hidden", R::integers(1, 4096), s.gru.hidden);
        r.boolean("actor", s.gru.actor_recurrent);
        r.boolean("critic", s.gru.critic_recurrent);
        r.integer("sequence_length", R::integers(1, 65536), s.gru.sequence_length);
        r.finish();
        if (!s.gru.actor_recurrent && !s.gru.critic_recurrent)
            r.fail(n, "a GRU in the actor, the critic or both", v);
    });
    top.visit("lr_plan", [&](const json& v, const std::string& n) {
        const std::string p = v.is_string() ? v.get<std::string>() : "";
        if (p == "constant")
            s.lr_plan = LrPlan::constant;
        else if (p == "linear")
            s.lr_plan = LrPlan::linear;
        else if (p == "per-stage")
            s.lr_plan = LrPlan::per_stage;
        else
            top.fail(n, "constant, linear or per-stage", v);
    });
    top.visit("ppo", [&](const json& v, const std::string& n) {
        detail::ObjectReader r(v, n, origin);
        maskrl::PpoConfig::for_each_field(s.ppo, [&](const maskrl::PpoField& f, auto& member) {
            using T = std::remove_cvref_t<decltype(member)>;
            const std::string key(f.name);
            if (owned_by_lr_plan(f.name)) return;
            if (f.name == "learner_threads")  // its name in runs recorded before the rename
                r.integer("matmul_threads", f.range, member);
            if constexpr (std::is_same_v<T, bool>)
                r.boolean(key, member);
            else if constexpr (std::is_same_v<T, float>)
                r.number(key, f.range, member);
            else if constexpr (std::is_same_v<T, std::optional<float>>)
                r.optional_number(key, f.range, member);
            else if constexpr (std::is_integral_v<T>)
                r.integer(key, f.range, member);
            else  // the schedule's kind, which lr_plan sets
                static_assert(std::is_same_v<T, maskrl::LrSchedule>, "a field type to read");
        });
        r.visit("precision", [&](const json& x, const std::string& k) {
            const auto p = x.is_string() ? maskrl::parse_precision(x.get<std::string>())
                                         : std::nullopt;
            if (!p) r.fail(k, "fp32 or bf16", x);
            s.ppo.precision = *p;
        });
        r.finish();
    });
    top.visit("network", [&](const json& v, const std::string& n) {
        detail::ObjectReader r(v, n, origin);
        r.visit("actor", [&](const json& x, const std::string& k) {
            s.ppo.network.actor_hidden = detail::read_layers(x, k, r);
        });
        r.visit("critic", [&](const json& x, const std::string& k) {
            s.ppo.network.critic_hidden = detail::read_layers(x, k, r);
        });
        r.visit("activation", [&](const json& x, const std::string& k) {
            const std::string a = x.is_string() ? x.get<std::string>() : "";
            if (a == "relu")
                s.ppo.network.activation = maskrl::Activation::relu;
            else if (a == "tanh")
                s.ppo.network.activation = maskrl::Activation::tanh;
            else
                r.fail(k, "relu or tanh", x);
        });
        r.number("policy_head_gain", maskrl::PpoConfig::policy_head_gain_range,
                 s.ppo.network.policy_head_gain);
        r.finish();
    });
    top.visit("curriculum", [&](const json& v, const std::string& n) {
        if (!v.is_array() || v.empty() || v.size() > 64) top.fail(n, "a list of 1 to 64 stages", v);
        std::vector<maskrl::envs::nav::CurriculumStage> stages;
        for (std::size_t i = 0; i < v.size(); ++i) {
            detail::ObjectReader r(v[i], n + "[" + std::to_string(i) + "]", origin);
            maskrl::envs::nav::CurriculumStage st;
            r.visit("map", [&](const json& x, const std::string& k) {
                const std::string m = x.is_string() ? x.get<std::string>() : "";
                if (m == "random")
                    st.difficulty.kind = MapKind::random;
                else if (m == "corridor")
                    st.difficulty.kind = MapKind::corridor;
                else
                    r.fail(k, "random or corridor", x);
            });
            using R = maskrl::SettingRange;
            r.integer("obstacles", R::integers(0, 25), st.difficulty.obstacles);
            r.integer("target_min", R::integers(1, 12), st.difficulty.target_min);
            r.integer("target_max", R::integers(1, 12), st.difficulty.target_max);
            r.integer("steps", R::integers(1, 0x1p40), st.steps);
            r.finish();
            const int limit = st.difficulty.kind == MapKind::corridor ? 6 : 12;
            if (st.difficulty.target_min > st.difficulty.target_max ||
                st.difficulty.target_max > limit)
                r.fail(r.name("target_max"),
                       "target_min <= target_max <= " + std::to_string(limit) + " for this map",
                       v[i]);
            stages.push_back(st);
        }
        s.curriculum = stages;
    });
    top.finish();
    try {
        s.ppo.lr_schedule = lr_schedule(s);
        s.ppo.lr_horizon = lr_horizon(s, 0);
        s.ppo.validate();
    } catch (const std::invalid_argument& e) {
        throw SettingsError(origin + ": " + e.what());
    }
    // the agent file, evaluation, search and the C export read raw observations
    if (s.ppo.normalize_observations) {
        throw SettingsError(origin + ": 'ppo.normalize_observations' = true, expected false "
                            "(maskrl-nav's agents act on raw sonar readings)");
    }
}

/// Every setting as JSON (what config.json records, and what apply_json reads back).
inline json to_json(const TrainSettings& s) {
    const auto& p = s.ppo;
    json ppo = json::object();
    maskrl::PpoConfig::for_each_field(p, [&](const maskrl::PpoField& f, const auto& member) {
        using T = std::remove_cvref_t<decltype(member)>;
        if (owned_by_lr_plan(f.name)) return;
        if constexpr (std::is_same_v<T, std::optional<float>>)
            ppo[std::string(f.name)] = member ? json(*member) : json(nullptr);
        else if constexpr (!std::is_enum_v<T>)  // the schedule's kind, which lr_plan sets
            ppo[std::string(f.name)] = member;
    });
    ppo["precision"] = std::string(maskrl::to_string(p.precision));
    json curriculum = json::array();
    for (const auto& st : s.curriculum)
        curriculum.push_back(
            {{"map", std::string(maskrl::envs::nav::to_string(st.difficulty.kind))},
             {"obstacles", st.difficulty.obstacles},
             {"target_min", st.difficulty.target_min},
             {"target_max", st.difficulty.target_max},
             {"steps", st.steps}});
    return {
        {"preset", s.preset},
        {"mask", std::string(maskrl::envs::nav::to_string(s.mask))},
        {"seed", s.seed},
        {"sonar_noise", s.sonar_noise},
        {"rolling_window", s.rolling_window},
        {"reward",
         {{"distance", s.reward.distance},
          {"angle", s.reward.angle},
          {"sensors", s.reward.sensors},
          {"reach", s.reward.reach},
          {"collision", s.reward.collision},
          {"step_cost", s.reward.step_cost},
          {"progress", s.reward.progress}}},
        {"decision_steps", s.decision_steps},
        {"stall_escape", s.stall_escape},
        {"eval_stall_escape", s.eval_stall_escape ? json(*s.eval_stall_escape) : json()},
        {"contact", std::string(maskrl::envs::nav::contact_model_name(s.contact))},
        {"physics", std::string(physics_name(s.physics))},
        {"policy", to_string(s.policy)},
        {"gru",
         {{"hidden", s.gru.hidden},
          {"actor", s.gru.actor_recurrent},
          {"critic", s.gru.critic_recurrent},
          {"sequence_length", s.gru.sequence_length}}},
        {"periodic_eval",
         {{"every", s.periodic_eval.every},
          {"seed", s.periodic_eval.seed},
          {"maps_per_set", s.periodic_eval.maps_per_set}}},
        {"lr_plan", to_string(s.lr_plan)},
        {"ppo", ppo},
        {"network",
         {{"actor", p.network.actor_hidden},
          {"critic", p.network.critic_hidden},
          {"activation", p.network.activation == maskrl::Activation::relu ? "relu" : "tanh"},
          {"policy_head_gain", p.network.policy_head_gain}}},
        {"curriculum", curriculum},
    };
}

}  // namespace nav_example
