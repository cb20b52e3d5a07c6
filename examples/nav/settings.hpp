#pragma once
// Training settings of maskrl-nav: the two presets, JSON overrides with strict validation, and
// the JSON record of every setting actually used.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <maskrl/envs/nav/map.hpp>
#include <maskrl/envs/nav/masks.hpp>
#include <maskrl/envs/nav/reward.hpp>
#include <maskrl/ppo.hpp>

namespace nav_example {

using nlohmann::json;
using maskrl::nav::Difficulty;
using maskrl::nav::MapKind;
using maskrl::nav::MaskKind;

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

/// Everything `maskrl-nav train` uses.
struct TrainSettings {
    std::string preset = "quick";
    MaskKind mask = MaskKind::advanced;
    std::uint64_t seed = 1;
    maskrl::PpoConfig ppo;
    LrPlan lr_plan = LrPlan::per_stage;
    std::vector<maskrl::nav::CurriculumStage> curriculum;
    bool sonar_noise = true;
    maskrl::nav::RewardWeights reward = maskrl::nav::RewardWeights::training();
    int rolling_window = 100;  ///< episodes in the rolling success / reward / length means

    long long total_steps() const {
        long long n = 0;
        for (const auto& s : curriculum) n += s.steps;
        return n;
    }
};

inline std::string to_string(LrPlan p) {
    return p == LrPlan::constant ? "constant" : p == LrPlan::linear ? "linear" : "per-stage";
}

/// The authors' protocol: their curriculum, MaskablePPO settings and networks, one environment.
inline TrainSettings paper_preset() {
    TrainSettings s;
    s.preset = "paper";
    s.ppo = maskrl::PpoConfig::paper(maskrl::nav::training_curriculum_steps);
    // the paper's networks are large enough for every core to pay (the result is the same)
    s.ppo.matmul_threads =
        static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
    s.lr_plan = LrPlan::per_stage;
    s.curriculum.assign(maskrl::nav::training_curriculum.begin(),
                        maskrl::nav::training_curriculum.end());
    return s;
}

/// Ours: the authors' curriculum scaled to 0.25 M steps, 16 environment copies, small networks
/// and large minibatches, and a collision weight of 10 instead of 100 in the training reward
/// (docs/RESULTS.md shows why: in our simulator the authors' weight makes PPO stop moving).
/// Trains an advanced-mask agent in about a minute on two cores.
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
    s.curriculum.assign(maskrl::nav::training_curriculum.begin(),
                        maskrl::nav::training_curriculum.end());
    const long long rollout = static_cast<long long>(s.ppo.n_steps) * s.ppo.n_envs;
    for (auto& stage : s.curriculum)
        stage.steps = std::max(rollout, stage.steps * 250'000 /
                                            maskrl::nav::training_curriculum_steps / rollout *
                                            rollout);
    return s;
}

/// The preset of that name, or nullopt.
inline std::optional<TrainSettings> preset_by_name(const std::string& name) {
    if (name == "paper") return paper_preset();
    if (name == "quick") return quick_preset();
    return std::nullopt;
}

/// Scales every stage so that the curriculum totals `steps` (each stage at least one update).
inline void scale_curriculum(TrainSettings& s, long long steps) {
    const double factor = static_cast<double>(steps) / static_cast<double>(s.total_steps());
    const long long rollout = static_cast<long long>(s.ppo.n_steps) * s.ppo.n_envs;
    for (auto& stage : s.curriculum) {
        const auto scaled = static_cast<long long>(std::llround(stage.steps * factor));
        stage.steps = std::max(rollout, scaled / rollout * rollout);
    }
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

    void integer(const std::string& key, long long lo, long long hi, auto& out) {
        visit(key, [&](const json& v, const std::string& n) {
            if (!v.is_number_integer()) fail(n, "an integer", v);
            if (v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi))
                fail(n, range(lo, hi), v);
            const long long x = v.get<long long>();
            if (x < lo || x > hi) fail(n, range(lo, hi), v);
            out = static_cast<std::remove_reference_t<decltype(out)>>(x);
        });
    }

    void number(const std::string& key, double lo, double hi, bool lo_open, float& out) {
        visit(key, [&](const json& v, const std::string& n) {
            if (!v.is_number()) fail(n, "a number", v);
            const double x = v.get<double>();
            if (!(x <= hi) || (lo_open ? !(x > lo) : !(x >= lo)))
                fail(n, std::string(lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + "]", v);
            out = static_cast<float>(x);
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
                throw SettingsError(origin_ + ": unknown key '" + name(key) + "'");
    }

    [[noreturn]] void fail(const std::string& key, const std::string& expected,
                           const json& got) const {
        throw SettingsError(origin_ + ": '" + key + "' = " + got.dump() + ", expected " +
                            expected);
    }

    std::string name(const std::string& key) const {
        return path_.empty() ? key : path_ + "." + key;
    }
    const std::string& origin() const { return origin_; }

private:
    static std::string fmt(double x) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%g", x);
        return buf;
    }
    static std::string range(long long lo, long long hi) {
        return "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    }
    const json& j_;
    std::string path_, origin_;
    std::set<std::string> seen_;
};

inline std::vector<int> read_layers(const json& v, const std::string& n, ObjectReader& r) {
    if (!v.is_array() || v.empty() || v.size() > 16)
        r.fail(n, "a list of 1 to 16 layer sizes", v);
    std::vector<int> out;
    for (const auto& x : v) {
        if (!x.is_number_integer() || x.get<long long>() < 1 || x.get<long long>() > 8192)
            r.fail(n, "layer sizes that are integers in [1, 8192]", v);
        out.push_back(x.get<int>());
    }
    return out;
}

}  // namespace detail

/// Applies the JSON object `j` (from `origin`, e.g. a file name) on top of `s`.
inline void apply_json(const json& j, const std::string& origin, TrainSettings& s) {
    detail::ObjectReader top(j, "", origin);
    top.visit("preset", [&](const json& v, const std::string& n) {  // a label of the record
        if (!v.is_string() || !preset_by_name(v.get<std::string>()))
            top.fail(n, "quick or paper", v);
        s.preset = v.get<std::string>();
    });
    top.visit("mask", [&](const json& v, const std::string& n) {
        const auto kind = v.is_string() ? maskrl::nav::parse_mask_kind(v.get<std::string>())
                                        : std::nullopt;
        if (!kind) top.fail(n, detail::mask_names(), v);
        s.mask = *kind;
    });
    top.visit("seed", [&](const json& v, const std::string& n) {
        if (!v.is_number_integer() || (v.is_number_integer() && !v.is_number_unsigned() &&
                                       v.get<long long>() < 0))
            top.fail(n, "an integer in [0, 2^64)", v);
        s.seed = v.get<std::uint64_t>();
    });
    top.boolean("sonar_noise", s.sonar_noise);
    top.integer("rolling_window", 1, 100000, s.rolling_window);
    top.visit("reward", [&](const json& v, const std::string& n) {
        detail::ObjectReader r(v, n, origin);
        auto weight = [&](const char* key, double& out) {
            float w = static_cast<float>(out);
            r.number(key, -1e6, 1e6, false, w);
            out = w;
        };
        weight("distance", s.reward.distance);
        weight("angle", s.reward.angle);
        weight("sensors", s.reward.sensors);
        weight("reach", s.reward.reach);
        weight("collision", s.reward.collision);
        r.finish();
    });
    top.visit("lr_plan", [&](const json& v, const std::string& n) {
        const std::string p = v.is_string() ? v.get<std::string>() : "";
        if (p == "constant") s.lr_plan = LrPlan::constant;
        else if (p == "linear") s.lr_plan = LrPlan::linear;
        else if (p == "per-stage") s.lr_plan = LrPlan::per_stage;
        else top.fail(n, "constant, linear or per-stage", v);
    });
    top.visit("ppo", [&](const json& v, const std::string& n) {
        detail::ObjectReader r(v, n, origin);
        auto& p = s.ppo;
        r.integer("n_envs", 1, 1024, p.n_envs);
        r.integer("n_steps", 1, 1 << 20, p.n_steps);
        r.integer("batch_size", 2, 1 << 24, p.batch_size);
        r.integer("n_epochs", 1, 100, p.n_epochs);
        r.number("gamma", 0, 1, true, p.gamma);
        r.number("gae_lambda", 0, 1, false, p.gae_lambda);
        r.number("clip_range", 0, 10, true, p.clip_range);
        r.visit("clip_range_vf", [&](const json& x, const std::string& k) {
            if (x.is_null()) {
                p.clip_range_vf.reset();
                return;
            }
            if (!x.is_number() || !(x.get<double>() > 0) || x.get<double>() > 1e6)
                r.fail(k, "null or a number in (0, 1e6]", x);
            p.clip_range_vf = x.get<float>();
        });
        r.number("ent_coef", 0, 100, false, p.ent_coef);
        r.number("vf_coef", 0, 100, false, p.vf_coef);
        r.number("max_grad_norm", 0, 1e6, true, p.max_grad_norm);
        r.boolean("clip_grad_per_network", p.clip_grad_per_network);
        r.number("learning_rate", 0, 1, true, p.learning_rate);
        r.visit("target_kl", [&](const json& x, const std::string& k) {
            if (x.is_null()) {
                p.target_kl.reset();
                return;
            }
            if (!x.is_number() || !(x.get<double>() > 0) || x.get<double>() > 100)
                r.fail(k, "null or a number in (0, 100]", x);
            p.target_kl = x.get<float>();
        });
        r.boolean("normalize_advantage", p.normalize_advantage);
        r.number("reward_scale", 0, 1e6, true, p.reward_scale);
        r.number("adam_eps", 0, 1, true, p.adam_eps);
        r.integer("env_threads", 1, 64, p.env_threads);
        r.integer("matmul_threads", 1, 256, p.matmul_threads);
        r.boolean("flush_denormals", p.flush_denormals);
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
            if (a == "relu") s.ppo.network.activation = maskrl::Activation::relu;
            else if (a == "tanh") s.ppo.network.activation = maskrl::Activation::tanh;
            else r.fail(k, "relu or tanh", x);
        });
        r.finish();
    });
    top.visit("curriculum", [&](const json& v, const std::string& n) {
        if (!v.is_array() || v.empty() || v.size() > 64) top.fail(n, "a list of 1 to 64 stages", v);
        std::vector<maskrl::nav::CurriculumStage> stages;
        for (std::size_t i = 0; i < v.size(); ++i) {
            detail::ObjectReader r(v[i], n + "[" + std::to_string(i) + "]", origin);
            maskrl::nav::CurriculumStage st;
            r.visit("map", [&](const json& x, const std::string& k) {
                const std::string m = x.is_string() ? x.get<std::string>() : "";
                if (m == "random") st.difficulty.kind = MapKind::random;
                else if (m == "corridor") st.difficulty.kind = MapKind::corridor;
                else r.fail(k, "random or corridor", x);
            });
            r.integer("obstacles", 0, 25, st.difficulty.obstacles);
            r.integer("target_min", 1, 12, st.difficulty.target_min);
            r.integer("target_max", 1, 12, st.difficulty.target_max);
            r.integer("steps", 1, 1LL << 40, st.steps);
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
        s.ppo.lr_schedule = maskrl::LrSchedule::linear;
        s.ppo.lr_horizon = std::max(1LL, s.total_steps());
        s.ppo.validate();
    } catch (const std::invalid_argument& e) {
        throw SettingsError(origin + ": " + e.what());
    }
}

/// Every setting as JSON (what config.json records, and what apply_json reads back).
inline json to_json(const TrainSettings& s) {
    const auto& p = s.ppo;
    json curriculum = json::array();
    for (const auto& st : s.curriculum)
        curriculum.push_back({{"map", std::string(maskrl::nav::to_string(st.difficulty.kind))},
                              {"obstacles", st.difficulty.obstacles},
                              {"target_min", st.difficulty.target_min},
                              {"target_max", st.difficulty.target_max},
                              {"steps", st.steps}});
    const auto opt = [](const std::optional<float>& x) { return x ? json(*x) : json(nullptr); };
    return {
        {"preset", s.preset},
        {"mask", std::string(maskrl::nav::to_string(s.mask))},
        {"seed", s.seed},
        {"sonar_noise", s.sonar_noise},
        {"rolling_window", s.rolling_window},
        {"reward",
         {{"distance", s.reward.distance}, {"angle", s.reward.angle},
          {"sensors", s.reward.sensors}, {"reach", s.reward.reach},
          {"collision", s.reward.collision}}},
        {"lr_plan", to_string(s.lr_plan)},
        {"ppo",
         {{"n_envs", p.n_envs}, {"n_steps", p.n_steps}, {"batch_size", p.batch_size},
          {"n_epochs", p.n_epochs}, {"gamma", p.gamma}, {"gae_lambda", p.gae_lambda},
          {"clip_range", p.clip_range}, {"clip_range_vf", opt(p.clip_range_vf)},
          {"ent_coef", p.ent_coef}, {"vf_coef", p.vf_coef}, {"max_grad_norm", p.max_grad_norm},
          {"clip_grad_per_network", p.clip_grad_per_network},
          {"learning_rate", p.learning_rate}, {"target_kl", opt(p.target_kl)},
          {"normalize_advantage", p.normalize_advantage}, {"reward_scale", p.reward_scale}, {"adam_eps", p.adam_eps},
          {"env_threads", p.env_threads}, {"matmul_threads", p.matmul_threads},
          {"flush_denormals", p.flush_denormals}}},
        {"network",
         {{"actor", p.network.actor_hidden},
          {"critic", p.network.critic_hidden},
          {"activation", p.network.activation == maskrl::Activation::relu ? "relu" : "tanh"}}},
        {"curriculum", curriculum},
    };
}

}  // namespace nav_example
