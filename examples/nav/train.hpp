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

/// train.csv's columns: the training's own (the rolling means over finished episodes), then
/// the periodic evaluation's, empty in the rows where none was due: success, reward, length and
/// steps in contact, the shares of the maps failed by each cause, and the critic's mean value
/// near the target ("nan" where no episode came within near_target_m).
inline constexpr std::string_view log_header =
    "total_steps,stage,episodes,success_rate,ep_reward_mean,ep_length_mean,policy_loss,"
    "value_loss,entropy,approx_kl,clip_fraction,explained_variance,learning_rate,"
    "steps_per_second,eval_success_rate,eval_reward_mean,eval_length_mean,"
    "eval_contact_steps_mean,eval_pressed_on_obstacle,eval_wedged,eval_parked_near_target,"
    "eval_parked_elsewhere,eval_moving,eval_value_near_target\n";
inline constexpr int log_training_columns = 14;
inline constexpr int log_eval_columns = 10;
/// The periodic evaluation's columns of logs written before the failure shares and the value
/// (they are read, and padded with "nan" on --resume).
inline constexpr int log_eval_columns_v1 = 4;
inline constexpr int log_columns = log_training_columns + log_eval_columns;

/// A periodic evaluation's fields in train.csv's column order.
inline std::array<double, log_eval_columns> eval_fields(const PeriodicEvalResult& r) {
    const auto& f = r.failure_shares;
    return {r.success_rate, r.reward_mean, r.length_mean, r.contact_steps_mean, f[0], f[1],
            f[2], f[3], f[4], r.value_near_target};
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
inline std::string log_rows_up_to(const fs::path& part, long long max_steps, std::size_t stages,
                                  TrainingCurves& curves) {
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(part, ec))) return {};
    const std::string text =
        maskrl::read_regular_file(part, maskrl::max_checkpoint_bytes, part.string());
    std::string kept;
    double previous_steps = 0;
    std::size_t begin = 0;
    while (begin < text.size()) {
        const std::size_t end = text.find('\n', begin);
        if (end == std::string::npos) break;  // no newline: the last row was cut
        std::string line = text.substr(begin, end - begin);
        begin = end + 1;
        double values[log_columns] = {};
        bool has_eval = false;
        if (!parse_log_row(line, values, has_eval)) continue;  // the header, or not a whole row
        if (!plausible_log_row(values, previous_steps, max_steps, stages)) continue;
        previous_steps = values[0];
        const auto fields = std::count(line.begin(), line.end(), ',') + 1;
        if (fields == log_training_columns)
            line += std::string(log_eval_columns, ',');
        else
            for (auto i = fields; i < log_columns; ++i) line += has_eval ? ",nan" : ",";
        kept += line + "\n";
        curves.add(values, has_eval);
    }
    return kept;
}

/// The periodic evaluation's success recorded in `best` (a best.mrl), or -1 when there is none
/// yet; a file that is there but unreadable is an error naming it.
inline double best_periodic_success(const fs::path& best) {
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(best, ec))) return -1.0;
    const auto sections = maskrl::read_checkpoint_file(best);
    const json meta = parse_json_limited(maskrl::require_section(sections, "meta", best.string()),
                                         best.string() + " (meta)");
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
    const auto sections = maskrl::read_checkpoint_file(agent);
    return settings_of_metadata(maskrl::require_section(sections, "meta", agent.string()),
                                agent.string());
}

/// Resets every copy at a stage's start (and, with memory, forgets every copy's state).
inline void reset_copies(maskrl::Ppo<NavEnv>& trainer) { trainer.envs().reset(); }
inline void reset_copies(maskrl::RecurrentPpo<NavEnv>& trainer) { trainer.reset_copies(); }

template <class Trainer>
void run_training(Trainer& trainer, const TrainSettings& s, const fs::path& out,
                  double progress_seconds, const TrainControl& control);

/// Trains an agent with `s`, writing agent.mrl, config.json, train.csv and curves.svg into
/// `out`. Prints a progress line every `progress_seconds` (0 = never). With `control.resume`
/// it continues from the checkpoint in `out` and ends with the same parameters, bit for bit,
/// as an uninterrupted run (the rolling log statistics restart empty). `s.policy` picks
/// Maskable PPO or its recurrent form (one process: not under MPI).
inline void train(const TrainSettings& s, const fs::path& out, double progress_seconds,
                  const TrainControl& control = {}) {
    const bool root = is_root(control.ranks);
    if (!root) progress_seconds = 0;
    if (s.policy == PolicyKind::gru && control.ranks)
        throw SettingsError("policy gru: recurrent training runs in one process (not under "
                            "mpirun)");
    maskrl::PpoConfig ppo = s.ppo;
    ppo.lr_schedule = lr_schedule(s);
    ppo.lr_horizon = lr_horizon(s, 0);
    maskrl::envs::nav::NavConfig env_config = maskrl::envs::nav::NavConfig::training();
    env_config.mask = s.mask;
    env_config.sonar_noise = s.sonar_noise;
    env_config.reward = s.reward;
    env_config.reward.progress_gamma = s.ppo.gamma;  // the shaping's discount is the learner's
    env_config.decision_steps = s.decision_steps;
    env_config.stall_escape = s.stall_escape;
    env_config.difficulty = s.curriculum.front().difficulty;
    if (s.policy == PolicyKind::gru) {
        maskrl::RecurrentPpo<NavEnv> trainer(NavEnv(env_config), ppo, s.gru, s.seed);
        run_training(trainer, s, out, progress_seconds, control);
    } else {
        maskrl::Ppo<NavEnv> trainer(NavEnv(env_config), ppo, s.seed,
                                    {.reducer = control.ranks, .check_every = 10});
        run_training(trainer, s, out, progress_seconds, control);
    }
}

/// train()'s loop with either trainer.
template <class Trainer>
void run_training(Trainer& trainer, const TrainSettings& s, const fs::path& out,
                  double progress_seconds, const TrainControl& control) {
    const bool root = is_root(control.ranks);
    const long long total = s.total_steps();
    TrainingCurves curves;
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
        if (control.stop_after_stages > 0 &&
            static_cast<std::size_t>(control.stop_after_stages) <= first_stage)
            throw UsageError("--stop-after-stages " + std::to_string(control.stop_after_stages) +
                             ": " + agent.string() + " has " + std::to_string(first_stage) +
                             " of " + std::to_string(s.curriculum.size()) +
                             " stages done already; give a later stage or leave it out");
        // a checkpoint is written when a stage is done: its step count lies in the last
        // iteration past that stage's end
        const long long done_at = stage_end(s, first_stage - 1);
        if (trainer.total_steps() < done_at ||
            trainer.total_steps() >= done_at + trainer.steps_per_iteration())
            throw maskrl::CheckpointError(
                agent.string() + " (progress): field 'total_steps' = " +
                std::to_string(trainer.total_steps()) + ", but stage " +
                std::to_string(first_stage) + " of the recorded curriculum ends at " +
                std::to_string(done_at) + " steps");
        // keep the whole log rows up to the checkpoint, and redraw the curves from them
        kept_rows = log_rows_up_to(part, trainer.total_steps(), s.curriculum.size(), curves);
    }
    if (!control.resume && root) {
        // the trainer exists, so the settings are good: this run's files replace an earlier
        // run's (the command refuses them without --force), and none of that run stays behind
        write_text_file(out / "config.json", json_file_text(to_json(s)));
        for (const char* stale : {"best.mrl", "train.csv", "curves.svg"}) {
            std::error_code ignored;
            fs::remove(out / stale, ignored);
        }
    }
    // on --resume the kept rows replace the old log in one atomic step, and the run appends
    std::optional<LogFile> csv;  // rank 0's
    if (root) {
        if (control.resume) write_text_file(part, std::string(log_header) + kept_rows);
        csv.emplace(part, control.resume);
        if (!control.resume) csv->write(log_header);
    }

    // The periodic evaluation: due at every multiple of `every` steps; the rows from the one
    // in flight on wait in `pending` until its result fills the first of them.
    const PeriodicEvalSettings& pe = s.periodic_eval;
    std::optional<PeriodicEvaluator> evaluator;
    if (pe.every > 0 && root)
        evaluator.emplace(pe, s.mask, s.decision_steps, s.acting_stall_escape());
    long long next_eval = pe.every > 0 ? (trainer.total_steps() / pe.every + 1) * pe.every : 0;
    double best_eval = control.resume && root ? best_periodic_success(out / "best.mrl") : -1.0;
    std::vector<std::string> pending;  // rows without their newline; the first awaits the eval
    int stages_done = static_cast<int>(first_stage);
    double eval_wait_seconds = 0;
    const auto finish_eval = [&](bool wait) {
        if (!evaluator || !evaluator->busy() || (!wait && !evaluator->ready())) return;
        const auto wait_start = std::chrono::steady_clock::now();
        auto [r, policy] = evaluator->take();
        eval_wait_seconds +=
            std::chrono::duration<double>(std::chrono::steady_clock::now() - wait_start).count();
        const auto values = eval_fields(r);
        std::string fields;
        for (double v : values) {
            char field[32];
            std::snprintf(field, sizeof field, "%s%.6g", fields.empty() ? "" : ",", v);
            fields += field;
        }
        // the row of the evaluated step ends in log_eval_columns empty fields (",,...,")
        std::string& row = pending.front();
        row.resize(row.size() - (log_eval_columns - 1));
        row += fields;
        curves.add_eval(static_cast<double>(r.total_steps), values.data());
        for (const auto& line : pending) csv->write(line + "\n");
        pending.clear();
        if (progress_seconds > 0)
            std::fprintf(stderr,
                         "evaluation at %lld steps: success %s on %d maps, %.0f steps in contact "
                         "per episode%s\n",
                         r.total_steps, percent(r.success_rate).c_str(), r.episodes,
                         r.contact_steps_mean, r.success_rate > best_eval ? " (best so far)" : "");
        if (r.success_rate > best_eval) {
            best_eval = r.success_rate;
            maskrl::CheckpointSections sections;
            policy.store(sections);
            json meta = agent_metadata(s, stages_done, r.total_steps);
            meta["periodic_eval"] = {{"success_rate", r.success_rate},
                                     {"episodes", r.episodes},
                                     {"seed", pe.seed},
                                     {"total_steps", r.total_steps}};
            sections["meta"] = meta.dump();
            maskrl::write_checkpoint_file(out / "best.mrl", sections);
        }
    };

    if (progress_seconds > 0)
        std::fprintf(stderr, "training %s policy with %s network products, %d learner thread(s)\n",
                     s.policy == PolicyKind::gru ? "a GRU" : "an MLP",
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
        reset_copies(trainer);
        trainer.set_lr_horizon(lr_horizon(s, k));
        while (trainer.total_steps() < stage_end(s, k)) {
            const maskrl::IterationStats st = trainer.iterate();
            if (control.ranks) inject_fault(control.ranks->rank(), trainer.iterations());
            for (const auto& e : st.episodes) window.add(e);
            const double elapsed =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            const double rate = (st.total_steps - start_steps) / std::max(elapsed, 1e-9);
            char fields[512];
            std::snprintf(fields, sizeof fields,
                          "%lld,%zu,%lld,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.1f",
                          st.total_steps, k, window.total(), window.success_rate(),
                          window.reward_mean(), window.length_mean(), st.policy_loss, st.value_loss,
                          st.entropy, st.approx_kl, st.clip_fraction, st.explained_variance,
                          st.learning_rate, rate);
            const std::string row = fields + std::string(log_eval_columns, ',');
            curves.add_training(static_cast<double>(st.total_steps), window.success_rate(),
                                window.reward_mean(), window.length_mean());
            finish_eval(false);
            if (evaluator && st.total_steps >= next_eval) {
                finish_eval(true);  // the last one must be done before the next starts
                evaluator->start(trainer.policy(), st.total_steps);
                next_eval = (st.total_steps / pe.every + 1) * pe.every;
            }
            if (evaluator && evaluator->busy())
                pending.emplace_back(row);
            else if (csv)
                csv->write(row + "\n");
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
        // the log and best.mrl are complete up to the checkpoint before it is written
        finish_eval(true);
        stages_done = static_cast<int>(k + 1);
        maskrl::CheckpointSections sections;
        maskrl::store_training(sections, trainer);  // every rank: it gathers their generators
        sections["meta"] = agent_metadata(s, static_cast<int>(k + 1), trainer.total_steps()).dump();
        if (root) {
            maskrl::write_checkpoint_file(out / "agent.mrl", sections);
            std::fprintf(stderr,
                         "stage %zu done at %lld steps: success %s over the last %d "
                         "episodes; checkpoint %s\n",
                         k + 1, trainer.total_steps(), percent(window.success_rate()).c_str(),
                         s.rolling_window, (out / "agent.mrl").c_str());
        }
        if (control.stop_after_stages > 0 &&
            k + 1 == static_cast<std::size_t>(control.stop_after_stages) &&
            k + 1 < s.curriculum.size())
            return;  // the partial log stays in train.csv.part for --resume
    }
    if (evaluator && progress_seconds > 0)
        std::fprintf(stderr, "periodic evaluation: training waited %.1f s for it\n",
                     eval_wait_seconds);
    if (!root) return;
    csv->close();
    std::error_code ec;
    fs::rename(part, csv_path, ec);
    if (ec) throw maskrl::CheckpointError(part + ": cannot rename to " + csv_path.string() + " (" +
                                          ec.message() + ")");
    std::vector<Panel> panels{
        {"success rate", {curves.success}},
        {"mean episode reward (training reward)", {curves.reward}},
        {"mean episode length (steps)", {curves.length}}};
    if (evaluator) {
        const std::string maps = std::to_string(6 * pe.maps_per_set) + " maps";
        panels[0].title = "success rate (training: rolling " + std::to_string(s.rolling_window) +
                          " finished episodes; periodic evaluation: " + maps + ")";
        panels[0].series.push_back(curves.eval_success);
        panels[2].series.push_back(curves.eval_length);
        panels.push_back({"periodic evaluation: mean steps in contact per episode (" + maps + ")",
                          {curves.eval_contact}});
        if (curves.has_failure_shares()) {
            panels.push_back({"periodic evaluation: share of the maps failed, by cause",
                              {curves.eval_failures.begin(), curves.eval_failures.end()}});
            panels.push_back({"periodic evaluation: critic value (training reward) within 1 m of "
                              "the target",
                              {curves.eval_value_near}});
        }
    } else {
        panels[0].title =
            "success rate (rolling " + std::to_string(s.rolling_window) + " finished episodes)";
    }
    write_text_file(out / "curves.svg",
                    plot_panels(panels, "maskrl-nav training: " +
                                            std::string(maskrl::envs::nav::to_string(s.mask)) +
                                            " mask, " + s.preset + " preset, seed " +
                                            std::to_string(s.seed)));
}

}  // namespace nav_example
