#pragma once
// `maskrl-nav train`: PPO through the curriculum, with checkpoints, CSV log, curves, progress.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <optional>
#include <filesystem>
#include <array>
#include <maskrl/checkpoint.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/ppo.hpp>
#include <maskrl/training_state.hpp>
#include <string>
#include <string_view>
#include <system_error>

#include "draw/curves_svg.hpp"
#include "files.hpp"
#include "settings.hpp"

namespace nav_example {

namespace fs = std::filesystem;
using maskrl::envs::nav::NavEnv;

/// The checkpoint's metadata section: what an evaluator needs to know about the agent.
inline json agent_metadata(const TrainSettings& s, int stages_done, long long steps) {
    return {{"format", "maskrl-nav agent"},
            {"mask", std::string(maskrl::envs::nav::to_string(s.mask))},
            {"observation_size", NavEnv::observation_size},
            {"stages_done", stages_done},
            {"total_steps", steps},
            {"settings", to_json(s)}};
}

/// Rolling means over the last `window` finished episodes.
class EpisodeWindow {
  public:
    explicit EpisodeWindow(int window) : window_(window) {}
    void add(const maskrl::EpisodeRecord& e) {
        episodes_.push_back(e);
        if (static_cast<int>(episodes_.size()) > window_) episodes_.pop_front();
        ++total_;
    }
    bool empty() const { return episodes_.empty(); }
    double success_rate() const {
        return mean([](const auto& e) { return e.success ? 1.0 : 0.0; });
    }
    double reward_mean() const {
        return mean([](const auto& e) { return e.episode_return; });
    }
    double length_mean() const {
        return mean([](const auto& e) { return double(e.length); });
    }
    long long total() const { return total_; }

  private:
    template <class F>
    double mean(F f) const {
        if (episodes_.empty()) return std::nan("");
        double sum = 0;
        for (const auto& e : episodes_) sum += f(e);
        return sum / static_cast<double>(episodes_.size());
    }
    int window_;
    std::deque<maskrl::EpisodeRecord> episodes_;
    long long total_ = 0;
};

inline std::string format_duration(double seconds) {
    if (!std::isfinite(seconds) || seconds < 0) return "?";
    const long s = std::lround(seconds);
    char buf[32];
    if (s >= 3600)
        std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, s / 60 % 60);
    else
        std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
    return buf;
}

/// "87%", or "-" before any episode has finished.
inline std::string percent(double fraction) {
    if (!std::isfinite(fraction)) return "-";
    char buf[16];
    std::snprintf(buf, sizeof buf, "%.0f%%", 100 * fraction);
    return buf;
}

/// train.csv's columns.
inline constexpr std::string_view log_header =
    "total_steps,stage,episodes,success_rate,ep_reward_mean,ep_length_mean,policy_loss,"
    "value_loss,entropy,approx_kl,clip_fraction,explained_variance,learning_rate,"
    "steps_per_second\n";

/// The rows of the partial log `part` (if there is one) up to `max_steps` steps, whole rows of
/// numbers only (a row cut by a crash or a full disk is dropped); each kept row's success, reward
/// and length are appended to `curves` (in that order).
inline std::string log_rows_up_to(const fs::path& part, long long max_steps,
                                  std::array<Series*, 3> curves) {
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(part, ec))) return {};
    const std::string text =
        maskrl::read_regular_file(part, maskrl::max_checkpoint_bytes, part.string());
    std::string kept;
    std::size_t begin = 0;
    while (begin < text.size()) {
        const std::size_t end = text.find('\n', begin);
        if (end == std::string::npos) break;  // no newline: the last row was cut
        const std::string line = text.substr(begin, end - begin);
        begin = end + 1;
        constexpr int columns = 14;
        double values[columns] = {};
        int used = 0, fields = 0;
        const char* p = line.c_str();
        while (fields < columns && std::sscanf(p, "%lf%n", &values[fields], &used) == 1) {
            p += used;
            ++fields;
            if (*p != ',') break;
            ++p;
        }
        if (fields != columns || *p != '\0') continue;  // the header, or not a whole row
        if (values[0] <= 0 || values[0] > static_cast<double>(max_steps)) continue;
        kept += line + "\n";
        for (Series* sr : curves) sr->x.push_back(values[0]);
        curves[0]->y.push_back(values[3]);
        curves[1]->y.push_back(values[4]);
        curves[2]->y.push_back(values[5]);
    }
    return kept;
}

/// How a training run starts and stops.
struct TrainControl {
    bool resume = false;        ///< continue from `out`/agent.mrl (its last finished stage)
    int stop_after_stages = 0;  ///< stop once this many stages are done (0 = run them all)
};

/// The training settings recorded in a checkpoint's metadata section `meta_text`, from the
/// checkpoint `origin` (a file name, for errors). Throws CheckpointError, UsageError or
/// SettingsError, each naming `origin`.
inline TrainSettings settings_of_metadata(std::string_view meta_text, const std::string& origin) {
    const json meta = parse_json_limited(meta_text, origin + " (meta)");
    const auto field = [&](const json& object, const char* key, const char* where) -> const json& {
        if (!object.is_object() || !object.contains(key))
            throw maskrl::CheckpointError(origin + " (meta): no field '" + std::string(where) +
                                          "'");
        return object[key];
    };
    const json& recorded = field(meta, "settings", "settings");
    const json& preset = field(recorded, "preset", "settings.preset");
    auto s = preset.is_string() ? preset_by_name(preset.get<std::string>()) : std::nullopt;
    if (!s)
        throw maskrl::CheckpointError(origin + " (meta): field 'settings.preset' = " +
                                      detail::ObjectReader::cut(preset.dump()) +
                                      ", expected quick or paper");
    apply_json(recorded, origin + " (recorded settings)", *s);
    return *s;
}

/// Reads the settings recorded in a checkpoint's metadata (for --resume).
inline TrainSettings settings_of_checkpoint(const fs::path& agent) {
    const auto sections = maskrl::read_checkpoint_file(agent);
    return settings_of_metadata(maskrl::require_section(sections, "meta", agent.string()),
                                agent.string());
}

/// Trains an agent with `s`, writing agent.mrl, config.json, train.csv and curves.svg into
/// `out`. Prints a progress line every `progress_seconds` (0 = never). With `control.resume`
/// it continues from the checkpoint in `out` and ends with the same parameters, bit for bit,
/// as an uninterrupted run (the rolling log statistics restart empty).
inline void train(const TrainSettings& s, const fs::path& out, double progress_seconds,
                  const TrainControl& control = {}) {
    if (!control.resume) write_text_file(out / "config.json", json_file_text(to_json(s)));
    maskrl::PpoConfig ppo = s.ppo;
    const long long total = s.total_steps();
    ppo.lr_schedule = lr_schedule(s);
    ppo.lr_horizon = lr_horizon(s, 0);
    maskrl::envs::nav::NavConfig env_config = maskrl::envs::nav::NavConfig::training();
    env_config.mask = s.mask;
    env_config.sonar_noise = s.sonar_noise;
    env_config.reward = s.reward;
    env_config.difficulty = s.curriculum.front().difficulty;
    maskrl::Ppo<NavEnv> trainer(NavEnv(env_config), ppo, s.seed);

    Series success{"success rate", "#1b9e77", {}, {}},
        reward{"mean episode reward", "#d95f02", {}, {}};
    Series length{"mean episode length", "#7570b3", {}, {}};
    std::size_t first_stage = 0;
    const fs::path csv_path = out / "train.csv";
    const std::string part = csv_path.string() + ".part";
    std::string kept_rows;
    if (control.resume) {
        const fs::path agent = out / "agent.mrl";
        const auto sections = maskrl::read_checkpoint_file(agent);
        maskrl::restore_training(sections, agent.string(), trainer);
        const json meta = parse_json_limited(
            maskrl::require_section(sections, "meta", agent.string()), agent.string() + " (meta)");
        const json stages_done = meta.contains("stages_done") ? meta["stages_done"] : json();
        if (!stages_done.is_number_unsigned() || stages_done.get<std::uint64_t>() < 1 ||
            stages_done.get<std::uint64_t>() > s.curriculum.size())
            throw maskrl::CheckpointError(
                agent.string() + " (meta): field 'stages_done' = " + stages_done.dump().substr(0, 40) +
                ", expected 1 to " + std::to_string(s.curriculum.size()));
        first_stage = stages_done.get<std::size_t>();
        if (first_stage == s.curriculum.size())
            throw std::runtime_error(agent.string() + ": training already finished");
        // a checkpoint is written when a stage is done: its step count lies in the last
        // iteration past that stage's end
        const long long done_at = stage_end(s, first_stage - 1);
        if (trainer.total_steps() < done_at ||
            trainer.total_steps() >= done_at + trainer.rollout_size())
            throw maskrl::CheckpointError(
                agent.string() + " (progress): field 'total_steps' = " +
                std::to_string(trainer.total_steps()) + ", but stage " +
                std::to_string(first_stage) + " of the recorded curriculum ends at " +
                std::to_string(done_at) + " steps");
        // keep the whole log rows up to the checkpoint, and redraw the curves from them
        kept_rows = log_rows_up_to(part, trainer.total_steps(), {&success, &reward, &length});
    }
    // on --resume the kept rows replace the old log in one atomic step, and the run appends
    if (control.resume) write_text_file(part, std::string(log_header) + kept_rows);
    LogFile csv(part, control.resume);
    if (!control.resume) csv.write(log_header);

    if (progress_seconds > 0)
        std::fprintf(stderr, "training with %s network products, %d learner thread(s)\n",
                     std::string(maskrl::to_string(s.ppo.precision)).c_str(),
                     s.ppo.learner_threads);
    EpisodeWindow window(s.rolling_window);
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    const long long start_steps = trainer.total_steps();
    for (std::size_t k = first_stage; k < s.curriculum.size(); ++k) {
        const auto& stage = s.curriculum[k];
        for (int i = 0; i < trainer.envs().size(); ++i)
            trainer.envs().env(i).set_difficulty(stage.difficulty);
        trainer.envs().reset();
        trainer.set_lr_horizon(lr_horizon(s, k));
        while (trainer.total_steps() < stage_end(s, k)) {
            const maskrl::IterationStats st = trainer.iterate();
            for (const auto& e : st.episodes) window.add(e);
            const double elapsed =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            const double rate = (st.total_steps - start_steps) / std::max(elapsed, 1e-9);
            char row[512];
            std::snprintf(row, sizeof row,
                          "%lld,%zu,%lld,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.1f\n",
                          st.total_steps, k, window.total(), window.success_rate(),
                          window.reward_mean(), window.length_mean(), st.policy_loss, st.value_loss,
                          st.entropy, st.approx_kl, st.clip_fraction, st.explained_variance,
                          st.learning_rate, rate);
            csv.write(row);
            success.x.push_back(st.total_steps);
            success.y.push_back(window.success_rate());
            reward.x.push_back(st.total_steps);
            reward.y.push_back(window.reward_mean());
            length.x.push_back(st.total_steps);
            length.y.push_back(window.length_mean());
            const auto now = std::chrono::steady_clock::now();
            if (progress_seconds > 0 &&
                std::chrono::duration<double>(now - last_print).count() >= progress_seconds) {
                last_print = now;
                std::fprintf(stderr,
                             "stage %zu/%zu | steps %lld/%lld | %.0f steps/s | success %s "
                             "(%lld episodes) | elapsed %s | left %s\n",
                             k + 1, s.curriculum.size(), st.total_steps, total, rate,
                             percent(window.success_rate()).c_str(), window.total(),
                             format_duration(elapsed).c_str(),
                             format_duration((total - st.total_steps) / rate).c_str());
            }
        }
        maskrl::CheckpointSections sections;
        maskrl::store_training(sections, trainer);
        sections["meta"] = agent_metadata(s, static_cast<int>(k + 1), trainer.total_steps()).dump();
        maskrl::write_checkpoint_file(out / "agent.mrl", sections);
        std::fprintf(stderr,
                     "stage %zu done at %lld steps: success %s over the last %d "
                     "episodes; checkpoint %s\n",
                     k + 1, trainer.total_steps(), percent(window.success_rate()).c_str(),
                     s.rolling_window, (out / "agent.mrl").c_str());
        if (control.stop_after_stages > 0 &&
            k + 1 == static_cast<std::size_t>(control.stop_after_stages) &&
            k + 1 < s.curriculum.size())
            return;  // the partial log stays in train.csv.part for --resume
    }
    csv.close();
    std::error_code ec;
    fs::rename(part, csv_path, ec);
    if (ec) throw maskrl::CheckpointError(part + ": cannot rename to " + csv_path.string() + " (" +
                                          ec.message() + ")");
    write_text_file(
        out / "curves.svg",
        plot_panels({{"success rate (rolling " + std::to_string(s.rolling_window) + " episodes)",
                      {success}},
                     {"mean episode reward", {reward}},
                     {"mean episode length (steps)", {length}}},
                    "maskrl-nav training: " + std::string(maskrl::envs::nav::to_string(s.mask)) +
                        " mask, " + s.preset + " preset, seed " + std::to_string(s.seed)));
}

}  // namespace nav_example
