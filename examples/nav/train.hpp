#pragma once
// `maskrl-nav train`: PPO through the curriculum, with checkpoints, CSV log, curves, progress.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <maskrl/checkpoint.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/ppo.hpp>
#include <maskrl/recurrent_ppo.hpp>
#include <maskrl/training_state.hpp>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "draw/curves_svg.hpp"
#include "files.hpp"
#include "nav_policy.hpp"
#include "parallel.hpp"
#include "periodic_eval.hpp"
#include "settings.hpp"

namespace nav_example {

namespace fs = std::filesystem;
using maskrl::envs::nav::NavEnv;

/// The checkpoint's metadata section: what an evaluator needs to know about the agent, and the
/// id of the run that wrote it (`run_id`; none when empty).
inline json agent_metadata(const TrainSettings& s, int stages_done, long long steps,
                           const std::string& run_id = {}) {
    json meta = {{"format", "maskrl-nav agent"},
                 {"mask", std::string(maskrl::envs::nav::to_string(s.mask))},
                 {"observation_size", NavEnv::observation_size},
                 {"stages_done", stages_done},
                 {"total_steps", steps},
                 {"settings", to_json(s)}};
    if (!run_id.empty()) meta["run_id"] = run_id;
    return meta;
}

/// The files a run writes into its folder (besides the lock): an earlier run's are refused
/// without --force and removed with it before the new run writes anything.
inline constexpr std::array<const char*, 6> run_file_names{
    "agent.mrl", "best.mrl", "config.json", "train.csv", "train.csv.part", "curves.svg"};

/// A run's id: 16 hexadecimal digits of a hash of all its settings (config.json's text),
/// written with its config.json, in every row of its log and in every checkpoint, so that
/// --resume can tell one run's files from another's. Runs with other settings get other ids;
/// a repeat of the same settings, which trains the same bits, gets the same one, so the agent
/// files of two such runs stay byte-identical. The thread counts, which never change the
/// bits, are left out. It never touches the training's bits.
inline std::string run_id_of_settings(TrainSettings s) {
    const maskrl::PpoConfig defaults;
    s.ppo.learner_threads = defaults.learner_threads;
    s.ppo.env_threads = defaults.env_threads;
    const std::string settings = to_json(s).dump();
    char text[17];
    std::snprintf(text, sizeof text, "%016llx",
                  static_cast<unsigned long long>(maskrl::fnv1a(std::string_view(settings))));
    return text;
}

/// The run id a file's JSON `j` records (field "run_id"; empty in files from before run ids);
/// `origin` names the file in errors.
inline std::string run_id_of(const json& j, const std::string& origin) {
    if (!j.is_object() || !j.contains("run_id")) return {};
    const json& field = j["run_id"];
    if (!field.is_string() || !valid_run_id(field.get<std::string>()))
        throw maskrl::CheckpointError(origin + ": field 'run_id' = " +
                                      detail::cut_for_message(field.dump()) +
                                      ", expected 16 hexadecimal digits");
    return field.get<std::string>();
}

/// Refuses the file `origin` when it records run `found`, not the checkpoint's run `expected`
/// (the checkpoint is `agent`): the folder mixes two runs.
inline void require_same_run(const std::string& origin, const std::string& found,
                             const std::string& expected, const std::string& agent) {
    if (found == expected) return;
    throw maskrl::CheckpointError(
        origin + ": of run " + (found.empty() ? std::string("(none recorded)") : found) +
        ", but " + agent + " is of run " + expected +
        ": the folder mixes two runs, and resuming would continue one under the other's files");
}

/// Rolling means over the last `window` finished episodes. A stage's checkpoint keeps them
/// (to_json, field "episode_window" of its metadata), so that a resumed run logs the same
/// rolling means as one that never stopped.
class EpisodeWindow {
  public:
    explicit EpisodeWindow(int window) : window_(window) {}

    /// {"total": episodes so far, "episodes": [[return, length, success, truncated], ...]}
    /// with the episodes of the window, oldest first. The returns are written to round-trip.
    json to_json() const {
        json list = json::array();
        for (const auto& e : episodes_)
            list.push_back({e.episode_return, e.length, e.success, e.truncated});
        return {{"total", total_}, {"episodes", std::move(list)}};
    }

    /// The window `field` records (to_json's form), for `window` episodes; throws
    /// CheckpointError naming `origin` and the field when it is not such a record.
    static EpisodeWindow from_json(const json& field, int window, const std::string& origin) {
        const auto bad = [&](const std::string& what) {
            return maskrl::CheckpointError(origin + ": field 'episode_window' " + what);
        };
        if (!field.is_object() || !field.contains("total") || !field.contains("episodes") ||
            !field["total"].is_number_integer() || !field["episodes"].is_array())
            throw bad("is not {\"total\": an integer, \"episodes\": a list}");
        const json& list = field["episodes"];
        const long long total = field["total"].get<long long>();
        if (list.size() > static_cast<std::size_t>(window) || total < 0 ||
            static_cast<std::size_t>(total) < list.size())
            throw bad("holds " + std::to_string(list.size()) + " episodes of " +
                      std::to_string(total) + ", expected at most the window's " +
                      std::to_string(window) + " and no more than the total");
        EpisodeWindow w(window);
        for (std::size_t i = 0; i < list.size(); ++i) {
            const json& e = list[i];
            if (!e.is_array() || e.size() != 4 || !e[0].is_number() || !e[1].is_number_integer() ||
                !e[2].is_boolean() || !e[3].is_boolean() || !std::isfinite(e[0].get<double>()) ||
                e[1].get<long long>() < 1)
                throw bad("episode " + std::to_string(i) + " = " + e.dump().substr(0, 80) +
                          ", expected [a finite return, a length >= 1, success, truncated]");
            maskrl::EpisodeRecord r;
            r.episode_return = e[0].get<double>();
            r.length = e[1].get<long long>();
            r.success = e[2].get<bool>();
            r.truncated = e[3].get<bool>();
            w.episodes_.push_back(r);
        }
        w.total_ = total;
        return w;
    }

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

/// train.csv's columns: the training's own (the rolling means over finished episodes), then
/// the periodic evaluation's, empty in the rows where none was due: success, reward, length and
/// steps in contact, the shares of the maps failed by each cause, and the critic's mean value
/// near the target ("nan" where no episode came within near_target_m); last the run's id
/// (run_id_of_settings; not counted in log_columns, which are the numbers).
inline constexpr std::array<std::string_view, 14> log_training_names = {
    "total_steps", "stage",   "episodes",  "success_rate",  "ep_reward_mean",
    "ep_length_mean", "policy_loss", "value_loss", "entropy", "approx_kl",
    "clip_fraction",  "explained_variance", "learning_rate", "steps_per_second"};
inline constexpr std::array<std::string_view, 10> log_eval_names = {
    "eval_success_rate",       "eval_reward_mean",     "eval_length_mean",
    "eval_contact_steps_mean", "eval_pressed_on_obstacle", "eval_wedged",
    "eval_parked_near_target", "eval_parked_elsewhere", "eval_moving",
    "eval_value_near_target"};
inline constexpr int log_training_columns = static_cast<int>(log_training_names.size());
inline constexpr int log_eval_columns = static_cast<int>(log_eval_names.size());
/// The periodic evaluation's columns of logs written before the failure shares and the value
/// (they are read, and padded with "nan" on --resume).
inline constexpr int log_eval_columns_v1 = 4;

/// train.csv's header line: the names above, then run_id.
inline const std::string& log_header() {
    static const std::string header = [] {
        std::string h;
        for (const auto names : {std::span<const std::string_view>(log_training_names),
                                 std::span<const std::string_view>(log_eval_names)})
            for (const std::string_view name : names) h += std::string(name) + ",";
        return h + "run_id\n";
    }();
    return header;
}

/// Fields of a train.csv row set by column name (one of `names`); text() joins them in the
/// header's order, and refuses (std::logic_error) a row with a column not set, so a field can
/// never land in another's column.
template <std::size_t N>
class LogFields {
  public:
    explicit LogFields(const std::array<std::string_view, N>& names) : names_(names) {}

    /// Sets column `name` to `value` written with the printf `format`.
    LogFields& set(std::string_view name, double value, const char* format = "%.6g") {
        char text[64];
        std::snprintf(text, sizeof text, format, value);
        fields_[index(name)] = text;
        return *this;
    }
    /// Sets an integer column.
    LogFields& set_integer(std::string_view name, long long value) {
        fields_[index(name)] = std::to_string(value);
        return *this;
    }
    /// The fields, comma-separated, in the header's order.
    std::string text() const {
        std::string out;
        for (std::size_t i = 0; i < N; ++i) {
            if (!fields_[i]) throw std::logic_error("train.csv: column " + std::string(names_[i]) +
                                                    " not set");
            out += (i ? "," : "") + *fields_[i];
        }
        return out;
    }

  private:
    std::size_t index(std::string_view name) const {
        for (std::size_t i = 0; i < N; ++i)
            if (names_[i] == name) return i;
        throw std::logic_error("train.csv has no column " + std::string(name));
    }
    const std::array<std::string_view, N>& names_;
    std::array<std::optional<std::string>, N> fields_;
};

inline constexpr int log_columns = log_training_columns + log_eval_columns;

/// A periodic evaluation's fields in train.csv's column order (log_eval_names).
inline std::array<double, log_eval_columns> eval_fields(const PeriodicEvalResult& r) {
    const auto& f = r.failure_shares;  // in periodic_failure_causes' order
    return {r.success_rate, r.reward_mean, r.length_mean, r.contact_steps_mean, f[0], f[1],
            f[2], f[3], f[4], r.value_near_target};
}

/// A periodic evaluation's part of a train.csv row, by column name.
inline std::string eval_row_text(const PeriodicEvalResult& r) {
    const auto& f = r.failure_shares;  // in periodic_failure_causes' order
    LogFields<log_eval_columns> row(log_eval_names);
    row.set("eval_success_rate", r.success_rate)
        .set("eval_reward_mean", r.reward_mean)
        .set("eval_length_mean", r.length_mean)
        .set("eval_contact_steps_mean", r.contact_steps_mean)
        .set("eval_pressed_on_obstacle", f[0])
        .set("eval_wedged", f[1])
        .set("eval_parked_near_target", f[2])
        .set("eval_parked_elsewhere", f[3])
        .set("eval_moving", f[4])
        .set("eval_value_near_target", r.value_near_target);
    return row.text();
}

/// The curves train.csv feeds (curves.svg).
struct TrainingCurves {
    Series success{"training: rolling success rate", "#1b9e77", {}, {}};
    Series reward{"training: rolling episode reward", "#d95f02", {}, {}};
    Series length{"training: rolling episode length", "#7570b3", {}, {}};
    Series eval_success{"periodic evaluation: success rate", "#e7298a", {}, {}};
    Series eval_length{"periodic evaluation: episode length", "#66a61e", {}, {}};
    Series eval_contact{"periodic evaluation: steps in contact", "#a6761d", {}, {}};
    /// The periodic evaluation's failures by cause (periodic_failure_causes order).
    std::array<Series, 5> eval_failures{
        Series{"pressed on an obstacle", "#d95f02", {}, {}},
        Series{"wedged without touch", "#7570b3", {}, {}},
        Series{"parked near the target", "#e7298a", {}, {}},
        Series{"parked elsewhere", "#66a61e", {}, {}},
        Series{"still moving", "#666666", {}, {}}};
    Series eval_value_near{"critic value within 1 m of the target", "#1b9e77", {}, {}};

    /// Adds one log row (log_columns numbers): its training means and, when it has them, its
    /// evaluation's.
    void add(const double* row, bool has_eval) {
        add_training(row[0], row[3], row[4], row[5]);
        if (has_eval) add_eval(row[0], row + log_training_columns);
    }
    void add_training(double steps, double success_rate, double reward_mean, double length_mean) {
        point(success, steps, success_rate);
        point(reward, steps, reward_mean);
        point(length, steps, length_mean);
    }
    /// Adds an evaluation's fields `e` (log_eval_columns, in train.csv's order; NaN for the
    /// fields an older log lacks).
    void add_eval(double steps, const double* e) {
        point(eval_success, steps, e[0]);
        point(eval_length, steps, e[2]);
        point(eval_contact, steps, e[3]);
        for (std::size_t k = 0; k < eval_failures.size(); ++k)
            point(eval_failures[k], steps, e[4 + k]);
        point(eval_value_near, steps, e[9]);
    }

    /// Whether any evaluation had the failure shares and value (logs since they were added).
    bool has_failure_shares() const {
        return std::any_of(eval_failures[0].y.begin(), eval_failures[0].y.end(),
                           [](double y) { return std::isfinite(y); });
    }

  private:
    static void point(Series& series, double x, double y) {
        series.x.push_back(x);
        series.y.push_back(y);
    }
};

/// Parses one train.csv row: 14 numbers, then (in logs written since the periodic evaluation)
/// 4 or (since its failure shares) 10 evaluation fields, all empty or all numbers ("nan" is a
/// number). Fills `values` (log_columns; the fields an older row lacks are NaN) and `has_eval`;
/// false for the header or a row that is not whole.
inline bool parse_log_row(const std::string& line, double (&values)[log_columns], bool& has_eval) {
    std::vector<std::string> fields;
    std::size_t begin = 0;
    while (true) {
        const std::size_t comma = line.find(',', begin);
        fields.push_back(line.substr(begin, comma == std::string::npos ? comma : comma - begin));
        if (comma == std::string::npos) break;
        begin = comma + 1;
    }
    const auto n = static_cast<int>(fields.size());
    if (n != log_training_columns && n != log_training_columns + log_eval_columns_v1 &&
        n != log_columns)
        return false;
    const auto number = [](const std::string& f, double& out) {
        int used = 0;
        return !f.empty() && std::sscanf(f.c_str(), "%lf%n", &out, &used) == 1 &&
               used == static_cast<int>(f.size());
    };
    for (int i = 0; i < log_training_columns; ++i)
        if (!number(fields[static_cast<std::size_t>(i)], values[i])) return false;
    int empty = 0;
    for (int i = log_training_columns; i < n; ++i) {
        const std::string& f = fields[static_cast<std::size_t>(i)];
        if (f.empty())
            ++empty;
        else if (!number(f, values[i]))
            return false;
    }
    if (empty != 0 && empty != n - log_training_columns) return false;
    for (int i = n; i < log_columns; ++i) values[i] = std::numeric_limits<double>::quiet_NaN();
    has_eval = n > log_training_columns && empty == 0;
    return true;
}

/// Whether parsed row `v` can be one that training wrote after a row at `previous_steps`: a
/// whole step count above that and at most `max_steps`, a stage below `stages`, no infinity,
/// and the rates (success, the evaluation's success and failure shares) NaN or in [0, 1].
inline bool plausible_log_row(const double (&v)[log_columns], double previous_steps,
                              long long max_steps, std::size_t stages) {
    const double steps = v[0], stage = v[1];
    if (!(steps > previous_steps) || steps > static_cast<double>(max_steps) ||
        steps != std::floor(steps))
        return false;
    if (!(stage >= 0) || stage >= static_cast<double>(stages) || stage != std::floor(stage))
        return false;
    for (const double x : v)
        if (std::isinf(x)) return false;
    const auto rate = [](double x) { return std::isnan(x) || (x >= 0 && x <= 1); };
    if (!rate(v[3]) || !rate(v[log_training_columns])) return false;  // the two successes
    for (int i = log_training_columns + 4; i < log_training_columns + 9; ++i)
        if (!rate(v[i])) return false;  // its failure shares
    return true;
}

/// The rows of the partial log `part` (if there is one) up to `max_steps` steps, whole rows of
/// numbers only (a row cut by a crash or a full disk is dropped) that training can have written
/// (plausible_log_row: steps rising, a stage of the `stages`, rates in [0, 1]), each with all
/// the evaluation columns (a row of an older log gets empty ones, or "nan" for the fields its
/// evaluation did not have); each kept row goes into `curves`.
///
/// With `run_id` (the checkpoint's, `agent` names it), every whole row must end in that id: a
/// row of another run, or of none, is refused naming both files. The kept rows end in it.
inline std::string log_rows_up_to(const fs::path& part, long long max_steps, std::size_t stages,
                                  TrainingCurves& curves, const std::string& run_id = {},
                                  const std::string& agent = {}) {
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(part, ec))) return {};
    const std::string text =
        maskrl::read_regular_file(part, maskrl::max_checkpoint_bytes, part.string());
    std::string kept;
    double previous_steps = 0;
    std::size_t begin = 0;
    for (long long line_number = 1; begin < text.size(); ++line_number) {
        const std::size_t end = text.find('\n', begin);
        if (end == std::string::npos) break;  // no newline: the last row was cut
        std::string line = text.substr(begin, end - begin);
        begin = end + 1;
        std::string row_run;
        if (const std::size_t comma = line.rfind(','); comma != std::string::npos &&
                                                       valid_run_id(line.substr(comma + 1))) {
            row_run = line.substr(comma + 1);
            line.resize(comma);
        }

        double values[log_columns] = {};
        bool has_eval = false;
        if (!parse_log_row(line, values, has_eval)) continue;  // the header, or not a whole row
        if (!run_id.empty())
            require_same_run(part.string() + " (line " + std::to_string(line_number) + ")",
                             row_run, run_id, agent);
        if (!plausible_log_row(values, previous_steps, max_steps, stages)) continue;
        previous_steps = values[0];
        const auto fields = std::count(line.begin(), line.end(), ',') + 1;
        if (fields == log_training_columns)
            line += std::string(log_eval_columns, ',');
        else
            for (auto i = fields; i < log_columns; ++i) line += has_eval ? ",nan" : ",";
        kept += line + (run_id.empty() ? "" : "," + run_id) + "\n";
        curves.add(values, has_eval);
    }
    return kept;
}

/// The periodic evaluation's success recorded in `best` (a best.mrl), or -1 when there is none
/// yet; a file that is there but unreadable, or whose policy does not load, is an error naming
/// it.
///
/// With `run_id` (the checkpoint `agent`'s), best.mrl must be of that run.
inline double best_periodic_success(const fs::path& best, const std::string& run_id = {},
                                    const std::string& agent = {}) {
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(best, ec))) return -1.0;
    const auto sections = read_checkpoint_named(best);
    // its policy too, as eval would read it: a NaN weight or a crafted space in it would
    // otherwise stay the best agent of the resumed run
    (void)load_nav_policy(sections, best.string(), NavEnv::observation_size,
                          maskrl::ActionSpace::discrete(NavEnv::action_count));
    const json meta = parse_json_limited(maskrl::require_section(sections, "meta", best.string()),
                                         best.string() + " (meta)");
    if (!run_id.empty())
        require_same_run(best.string(), run_id_of(meta, best.string() + " (meta)"), run_id, agent);
    const json pe = meta.is_object() && meta.contains("periodic_eval") ? meta["periodic_eval"]
                                                                       : json();
    const json rate = pe.is_object() && pe.contains("success_rate") ? pe["success_rate"] : json();
    if (!rate.is_number() || !(rate.get<double>() >= 0 && rate.get<double>() <= 1))
        throw maskrl::CheckpointError(best.string() +
                                      " (meta): field 'periodic_eval.success_rate' = " +
                                      rate.dump().substr(0, 40) + ", expected a number in [0, 1]");
    return rate.get<double>();
}

/// How a training run starts and stops.
struct TrainControl {
    bool resume = false;        ///< continue from `out`/agent.mrl (its last finished stage)
    int stop_after_stages = 0;  ///< stop once this many stages are done (0 = run them all)
    /// The ranks of a data-parallel run (null: this process alone). Every rank trains; rank 0
    /// alone writes the files, prints and runs the periodic evaluation.
    maskrl::Reducer* ranks = nullptr;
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
                                      ", expected " + preset_names);
    apply_json(recorded, origin + " (recorded settings)", *s);
    return *s;
}

/// Reads the settings recorded in a checkpoint's metadata (for --resume).
inline TrainSettings settings_of_checkpoint(const fs::path& agent) {
    const auto sections = read_checkpoint_named(agent);
    return settings_of_metadata(maskrl::require_section(sections, "meta", agent.string()),
                                agent.string());
}

/// Trains an agent with `s`, writing agent.mrl, config.json, train.csv and curves.svg into
/// `out`. Prints a progress line every `progress_seconds` (0 = never). With `control.resume`
/// it continues from the checkpoint in `out` and ends with the same parameters, bit for bit,
/// as an uninterrupted run (the rolling log statistics restart empty). `s.policy` picks
/// Maskable PPO or its recurrent form (one process: not under MPI). Defined in train.cpp, the
/// one translation unit that instantiates the trainers for NavEnv (the library
/// maskrl-nav-core, which maskrl-nav and the example's tests link).
void train(const TrainSettings& s, const fs::path& out, double progress_seconds,
           const TrainControl& control = {});

}  // namespace nav_example
