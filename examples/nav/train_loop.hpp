#pragma once
// `maskrl-nav train`'s loop (run_training) for either trainer, compiled once per trainer:
// train_mlp.cpp instantiates it for Ppo<NavEnv>, train_gru.cpp for RecurrentPpo<NavEnv>, two
// files that build side by side; train.cpp chooses between them.
#include "train.hpp"

namespace nav_example {

/// Trains an MLP policy (Ppo) on copies of `env` (train_mlp.cpp).
void train_with_mlp(const maskrl::envs::nav::NavConfig& env, const maskrl::PpoConfig& ppo,
                    const TrainSettings& s, const fs::path& out, double progress_seconds,
                    const TrainControl& control);
/// Trains a GRU policy (RecurrentPpo) on copies of `env` (train_gru.cpp).
void train_with_gru(const maskrl::envs::nav::NavConfig& env, const maskrl::PpoConfig& ppo,
                    const TrainSettings& s, const fs::path& out, double progress_seconds,
                    const TrainControl& control);

/// Resets every copy at a stage's start (and, with memory, forgets every copy's state).
inline void reset_copies(maskrl::Ppo<NavEnv>& trainer) { trainer.envs().reset(); }
inline void reset_copies(maskrl::RecurrentPpo<NavEnv>& trainer) { trainer.reset_copies(); }

/// The one line of a run stopped by `sig` at `steps` steps (stage `stage` of `stages` under
/// way), `stages_done` of them checkpointed.
inline std::string stopped_line(int sig, const fs::path& out, long long steps, std::size_t stage,
                                std::size_t stages, int stages_done, long long checkpoint_steps) {
    const std::string at = "stopped by " + signals::name(sig) + " at " + std::to_string(steps) +
                           " steps (stage " + std::to_string(stage) + " of " +
                           std::to_string(stages) + ")";
    if (stages_done == 0)
        return at + ", before the first stage ended: no checkpoint to resume from (the partial "
                    "log " + (out / "train.csv.part").string() + " only); start again with: "
                    "maskrl-nav train --out " + out.string() + " --force";
    return at + ": kept " + (out / "agent.mrl").string() + ", the checkpoint at the end of stage " +
           std::to_string(stages_done) + " (" + std::to_string(checkpoint_steps) +
           " steps), with the log and best.mrl up to it; continue with: maskrl-nav train "
           "--resume " + out.string();
}

/// Where a resumed run takes up: the first stage still to train, the run's id (empty for a
/// run from before run ids) and the log rows up to the checkpoint.
struct ResumePoint {
    std::size_t first_stage = 0;
    std::string run_id, kept_rows;
    std::optional<EpisodeWindow> window;  ///< the checkpoint's rolling window (none before it had one)
};

/// --resume: restores `trainer` from `out`/agent.mrl, checks that the folder's files are this
/// run's and that the checkpoint ends a stage of `s`'s curriculum, and redraws `curves` from
/// the kept log rows (the log `part`).
template <class Trainer>
ResumePoint resume_run(Trainer& trainer, const TrainSettings& s, const fs::path& out,
                       const std::string& part, bool root, const TrainControl& control,
                       TrainingCurves& curves) {
    ResumePoint r;
    const fs::path agent = out / "agent.mrl";
    const auto sections = read_checkpoint_named(agent);
    maskrl::restore_training(sections, agent.string(), trainer);
    const json meta = parse_json_limited(
        maskrl::require_section(sections, "meta", agent.string()), agent.string() + " (meta)");
    const json stages_done = meta.contains("stages_done") ? meta["stages_done"] : json();
    if (!stages_done.is_number_unsigned() || stages_done.get<std::uint64_t>() < 1 ||
        stages_done.get<std::uint64_t>() > s.curriculum.size())
        throw maskrl::CheckpointError(
            agent.string() + " (meta): field 'stages_done' = " + stages_done.dump().substr(0, 40) +
            ", expected 1 to " + std::to_string(s.curriculum.size()));
    r.first_stage = stages_done.get<std::size_t>();
    // the folder's other files must be this run's (files from before run ids have none)
    r.run_id = run_id_of(meta, agent.string() + " (meta)");
    if (meta.contains("episode_window"))
        r.window = EpisodeWindow::from_json(meta["episode_window"], s.rolling_window,
                                            agent.string() + " (meta)");
    if (!r.run_id.empty() && root) {
        const fs::path config = out / "config.json";
        if (std::error_code ec; fs::exists(fs::symlink_status(config, ec))) {
            const std::string text = maskrl::read_regular_file(config, max_json_bytes,
                                                               config.string());
            require_same_run(config.string(),
                             run_id_of(parse_json_limited(text, config.string()),
                                       config.string()),
                             r.run_id, agent.string());
        }
    }
    if (r.first_stage == s.curriculum.size())
        throw std::runtime_error(agent.string() + ": training already finished");
    if (control.stop_after_stages > 0 &&
        static_cast<std::size_t>(control.stop_after_stages) <= r.first_stage)
        throw UsageError("--stop-after-stages " + std::to_string(control.stop_after_stages) +
                         ": " + agent.string() + " has " + std::to_string(r.first_stage) +
                         " of " + std::to_string(s.curriculum.size()) +
                         " stages done already; give a later stage or leave it out");
    // a checkpoint is written when a stage is done: its step count lies in the last
    // iteration past that stage's end
    const long long done_at = stage_end(s, r.first_stage - 1);
    if (trainer.total_steps() < done_at ||
        trainer.total_steps() >= done_at + trainer.steps_per_iteration())
        throw maskrl::CheckpointError(
            agent.string() + " (progress): field 'total_steps' = " +
            std::to_string(trainer.total_steps()) + ", but stage " +
            std::to_string(r.first_stage) + " of the recorded curriculum ends at " +
            std::to_string(done_at) + " steps");
    // keep the whole log rows up to the checkpoint, and redraw the curves from them
    r.kept_rows = log_rows_up_to(part, trainer.total_steps(), s.curriculum.size(), curves,
                                 r.run_id, agent.string());
    return r;
}

/// A new run in `out`: the earlier run's files go first, then config.json with the run's id
/// (returned).
inline std::string start_run(const TrainSettings& s, const fs::path& out) {
    // the trainer exists, so the settings are good: this run's files replace an earlier
    // run's (the command refuses them without --force). Every file of that run goes before
    // the first of this one is written, so a run stopped at any moment leaves no mix of
    // two runs behind (with no agent.mrl yet, --resume refuses the folder)
    for (const char* stale : run_file_names) {
        std::error_code ec;
        if (!fs::remove(out / stale, ec) && ec)
            throw maskrl::FileError((out / stale).string() +
                                    ": cannot remove the earlier run's file (" + ec.message() +
                                    ")");
    }
    const std::string run_id = run_id_of_settings(s);
    json config = to_json(s);
    config["run_id"] = run_id;
    write_text_file(out / "config.json", json_file_text(config));
    return run_id;
}

/// The periodic evaluation's side of a run (rank 0's): the evaluator, when the next one is
/// due, the best success so far (kept as best.mrl), and the log rows of the iterations since the
/// evaluation in flight began, which wait for its result to fill the first of them.
class PeriodicEvalBook {
  public:
    /// For the run `s` writing to `out` (`run_id`: the log rows' last field, possibly empty),
    /// at `steps` steps; `resume`: read the best success so far from out/best.mrl.
    PeriodicEvalBook(const TrainSettings& s, const fs::path& out, const std::string& run_id,
                     bool resume, bool root, long long steps, double progress_seconds)
        : s_(s), out_(out), run_id_(run_id), id_field_(run_id.empty() ? "" : "," + run_id),
          progress_seconds_(progress_seconds) {
        const PeriodicEvalSettings& pe = s.periodic_eval;
        if (pe.every <= 0 || !root) return;
        evaluator_.emplace(pe, s.mask, s.decision_steps, s.acting_stall_escape(), s.contact,
                           s.physics);
        next_eval_ = (steps / pe.every + 1) * pe.every;
        if (resume)
            best_ = best_periodic_success(out / "best.mrl", run_id, (out / "agent.mrl").string());
    }

    /// Whether this run evaluates periodically.
    bool enabled() const { return evaluator_.has_value(); }
    /// Whether an evaluation is in flight.
    bool busy() const { return evaluator_ && evaluator_->busy(); }
    /// Seconds the training waited for evaluations to finish.
    double waited_seconds() const { return waited_seconds_; }

    /// Starts evaluating `policy` if one is due at `steps` (the last must be done first).
    template <class Policy>
    void start_if_due(const Policy& policy, long long steps, LogFile& csv,
                      TrainingCurves& curves, int stages_done) {
        if (!evaluator_ || steps < next_eval_) return;
        finish(true, csv, curves, stages_done);
        evaluator_->start(policy, steps);
        next_eval_ = (steps / s_.periodic_eval.every + 1) * s_.periodic_eval.every;
    }

    /// An iteration's log row (without its run id and newline): written at once, or kept until
    /// the evaluation in flight ends.
    void add_row(const std::string& row, LogFile& csv) {
        if (busy())
            pending_.push_back(row);
        else
            csv.write(row + id_field_ + "\n");
    }

    /// Takes the result of the evaluation in flight if it has finished (with `wait`: once it
    /// has): fills its row, writes the rows that waited, and keeps the policy as best.mrl when
    /// it beat every earlier evaluation.
    void finish(bool wait, LogFile& csv, TrainingCurves& curves, int stages_done) {
        if (!busy() || (!wait && !evaluator_->ready())) return;
        const auto wait_start = std::chrono::steady_clock::now();
        auto [r, policy] = evaluator_->take();
        waited_seconds_ +=
            std::chrono::duration<double>(std::chrono::steady_clock::now() - wait_start).count();
        const auto values = eval_fields(r);
        // the row of the evaluated step ends in log_eval_columns empty fields (",,...,")
        std::string& row = pending_.front();
        row.resize(row.size() - (log_eval_columns - 1));
        row += eval_row_text(r);
        curves.add_eval(static_cast<double>(r.total_steps), values.data());
        for (const auto& line : pending_) csv.write(line + id_field_ + "\n");
        pending_.clear();
        if (progress_seconds_ > 0)
            std::fprintf(stderr,
                         "evaluation at %lld steps: success %s on %d maps, %.0f steps in contact "
                         "per episode%s\n",
                         r.total_steps, percent(r.success_rate).c_str(), r.episodes,
                         r.contact_steps_mean, r.success_rate > best_ ? " (best so far)" : "");
        if (r.success_rate <= best_) return;
        best_ = r.success_rate;
        maskrl::CheckpointSections sections;
        policy.store(sections);
        json meta = agent_metadata(s_, stages_done, r.total_steps, run_id_);
        meta["periodic_eval"] = {{"success_rate", r.success_rate},
                                 {"episodes", r.episodes},
                                 {"seed", s_.periodic_eval.seed},
                                 {"total_steps", r.total_steps}};
        sections["meta"] = meta.dump();
        maskrl::write_checkpoint_file(out_ / "best.mrl", sections);
    }

  private:
    const TrainSettings& s_;
    fs::path out_;
    std::string run_id_, id_field_;
    double progress_seconds_ = 0;
    std::optional<PeriodicEvaluator> evaluator_;
    long long next_eval_ = 0;
    double best_ = -1.0;
    double waited_seconds_ = 0;
    std::vector<std::string> pending_;  // rows without their newline; the first awaits the eval
};

/// curves.svg of a finished run: training success, reward and length, and with the periodic
/// evaluation (`with_eval`) its success, length, contact, failures and critic value.
inline std::string run_curves_svg(const TrainingCurves& curves, const TrainSettings& s,
                                  bool with_eval) {
    std::vector<Panel> panels{
        {"success rate", {curves.success}},
        {"mean episode reward (training reward)", {curves.reward}},
        {"mean episode length (steps)", {curves.length}}};
    if (with_eval) {
        const std::string maps = std::to_string(6 * s.periodic_eval.maps_per_set) + " maps";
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
    return plot_panels(panels, "maskrl-nav training: " +
                                   std::string(maskrl::envs::nav::to_string(s.mask)) +
                                   " mask, " + s.preset + " preset, seed " +
                                   std::to_string(s.seed));
}

/// The run's log as a run opens it: the partial log `part` (on --resume, the rows up to the
/// checkpoint, which replace the old log in one atomic step; rank 0's only), the run's id and
/// the stage it starts at.
struct RunStart {
    std::size_t first_stage = 0;
    std::string run_id;  // run_id_of_settings; empty when resuming a run from before run ids
    std::optional<LogFile> csv;
    std::optional<EpisodeWindow> window;  // on --resume, the checkpoint's rolling window
};

/// Opens a new run in `out` into `r`, or the interrupted one with control.resume (its curves
/// so far into `curves`). (`r` is filled in place: its log file cannot be moved.)
template <class Trainer>
void open_run(RunStart& r, Trainer& trainer, const TrainSettings& s, const fs::path& out,
              const std::string& part, bool root, const TrainControl& control,
              TrainingCurves& curves) {
    std::string kept_rows;
    if (control.resume) {
        ResumePoint p = resume_run(trainer, s, out, part, root, control, curves);
        r.first_stage = p.first_stage;
        r.run_id = std::move(p.run_id);
        kept_rows = std::move(p.kept_rows);
        r.window = std::move(p.window);
    } else if (root) {
        r.run_id = start_run(s, out);
    }
    if (root) {
        if (control.resume) write_text_file(part, log_header() + kept_rows);
        r.csv.emplace(part, control.resume);
        if (!control.resume) r.csv->write(log_header());
    }
}

/// One iteration's row of train.csv: the training columns, by name, then the periodic
/// evaluation's columns left empty.
inline std::string training_row(const maskrl::IterationStats& st, std::size_t stage,
                                const EpisodeWindow& window, double steps_per_second) {
    LogFields<log_training_columns> fields(log_training_names);
    fields.set_integer("total_steps", st.total_steps)
        .set_integer("stage", static_cast<long long>(stage))
        .set_integer("episodes", window.total())
        .set("success_rate", window.success_rate())
        .set("ep_reward_mean", window.reward_mean())
        .set("ep_length_mean", window.length_mean())
        .set("policy_loss", st.policy_loss)
        .set("value_loss", st.value_loss)
        .set("entropy", st.entropy)
        .set("approx_kl", st.approx_kl)
        .set("clip_fraction", st.clip_fraction)
        .set("explained_variance", st.explained_variance)
        .set("learning_rate", st.learning_rate)
        .set("steps_per_second", steps_per_second, "%.1f");
    return fields.text() + std::string(log_eval_columns, ',');
}

/// The progress line: stage, steps, rate, success, elapsed time and the time left.
inline void print_progress(std::size_t stage, std::size_t stages, long long steps, long long total,
                           double steps_per_second, const EpisodeWindow& window,
                           double elapsed) {
    std::fprintf(stderr,
                 "stage %zu/%zu | steps %lld/%lld | %.0f steps/s | success %s (%lld episodes) | "
                 "elapsed %s | left %s\n",
                 stage + 1, stages, steps, total, steps_per_second,
                 percent(window.success_rate()).c_str(), window.total(),
                 format_duration(elapsed).c_str(),
                 format_duration((total - steps) / steps_per_second).c_str());
}

/// The checkpoint at the end of stage `k`: every rank takes part (store_training gathers their
/// generators), rank 0 writes agent.mrl and says so.
template <class Trainer>
void write_stage_checkpoint(Trainer& trainer, const TrainSettings& s, std::size_t k,
                            const std::string& run_id, const fs::path& out, bool root,
                            const EpisodeWindow& window) {
    maskrl::CheckpointSections sections;
    maskrl::store_training(sections, trainer);
    json meta = agent_metadata(s, static_cast<int>(k + 1), trainer.total_steps(), run_id);
    meta["episode_window"] = window.to_json();
    sections["meta"] = meta.dump();
    if (!root) return;
    maskrl::write_checkpoint_file(out / "agent.mrl", sections);
    std::fprintf(stderr,
                 "stage %zu done at %lld steps: success %s over the last %d episodes; "
                 "checkpoint %s\n",
                 k + 1, trainer.total_steps(), percent(window.success_rate()).c_str(),
                 s.rolling_window, (out / "agent.mrl").c_str());
}

/// The end of a whole run (rank 0): the partial log renamed to train.csv, and curves.svg.
inline void finish_run(LogFile& csv, const std::string& part, const fs::path& out,
                       const TrainingCurves& curves, const TrainSettings& s, bool evals) {
    csv.close();
    const fs::path csv_path = out / "train.csv";
    std::error_code ec;
    fs::rename(part, csv_path, ec);
    if (ec)
        throw maskrl::FileError(part + ": cannot rename to " + csv_path.string() + " (" +
                                ec.message() + ")");
    write_text_file(out / "curves.svg", run_curves_svg(curves, s, evals));
}

/// train()'s loop with either trainer: the curriculum's stages, each a loop of iterations
/// (logged, with the periodic evaluation and the progress line) and a checkpoint at its end.
template <class Trainer>
void run_training(Trainer& trainer, const TrainSettings& s, const fs::path& out,
                  double progress_seconds, const TrainControl& control) {
    const bool root = is_root(control.ranks);
    const long long total = s.total_steps();
    TrainingCurves curves;
    const std::string part = (out / "train.csv").string() + ".part";
    RunStart run;
    open_run(run, trainer, s, out, part, root, control, curves);
    PeriodicEvalBook evals(s, out, run.run_id, control.resume && root, root,
                           trainer.total_steps(), progress_seconds);
    int stages_done = static_cast<int>(run.first_stage);
    const auto finish_eval = [&](bool wait) { evals.finish(wait, *run.csv, curves, stages_done); };

    if (progress_seconds > 0)
        std::fprintf(stderr,
                     "training %s policy with %s network products (%s), %d learner thread(s)\n",
                     s.policy == PolicyKind::gru ? "a GRU" : "an MLP",
                     std::string(maskrl::to_string(s.ppo.precision)).c_str(),
                     maskrl::products_backend().c_str(), s.ppo.learner_threads);
    // a resumed run goes on from the checkpoint's window, so its log reads as if it had not
    // stopped (a checkpoint from before the window was kept starts an empty one)
    EpisodeWindow window = run.window ? *run.window : EpisodeWindow(s.rolling_window);
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    const long long start_steps = trainer.total_steps();
    long long checkpoint_steps = start_steps;  // of the last checkpoint (on --resume, its own)
    // SIGINT / SIGTERM (polled between iterations; under MPI the signals keep their default)
    const auto stop_if_asked = [&](std::size_t stage) {
        if (const int sig = stop_signal(); sig != 0 && !control.ranks) {
            // the evaluator's thread is waited for as the stop unwinds: say why it takes a while
            if (evals.busy())
                std::fprintf(stderr,
                             "maskrl-nav: %s: stopping once the periodic evaluation in flight "
                             "has finished\n",
                             signals::name(sig).c_str());
            throw StoppedBySignal(sig, stopped_line(sig, out, trainer.total_steps(), stage + 1,
                                                    s.curriculum.size(), stages_done,
                                                    checkpoint_steps));
        }
    };
    for (std::size_t k = run.first_stage; k < s.curriculum.size(); ++k) {
        for (int i = 0; i < trainer.envs().size(); ++i)
            trainer.envs().env(i).set_difficulty(s.curriculum[k].difficulty);
        reset_copies(trainer);
        trainer.set_lr_horizon(lr_horizon(s, k));
        while (trainer.total_steps() < stage_end(s, k)) {
            const maskrl::IterationStats st = trainer.iterate();
            if (control.ranks) inject_fault(control.ranks->rank(), trainer.iterations());
            for (const auto& e : st.episodes) window.add(e);
            const double elapsed =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            const double rate = (st.total_steps - start_steps) / std::max(elapsed, 1e-9);
            curves.add_training(static_cast<double>(st.total_steps), window.success_rate(),
                                window.reward_mean(), window.length_mean());
            if (root) {
                finish_eval(false);
                evals.start_if_due(trainer.policy(), st.total_steps, *run.csv, curves,
                                   stages_done);
                evals.add_row(training_row(st, k, window, rate), *run.csv);
            }
            const auto now = std::chrono::steady_clock::now();
            if (progress_seconds > 0 &&
                std::chrono::duration<double>(now - last_print).count() >= progress_seconds) {
                last_print = now;
                print_progress(k, s.curriculum.size(), st.total_steps, total, rate, window,
                               elapsed);
            }
            // the iteration that ends a stage goes on to write its checkpoint first
            if (trainer.total_steps() < stage_end(s, k)) stop_if_asked(k);
        }
        // the log and best.mrl are complete up to the checkpoint before it is written
        if (root) finish_eval(true);
        stages_done = static_cast<int>(k + 1);
        write_stage_checkpoint(trainer, s, k, run.run_id, out, root, window);
        checkpoint_steps = trainer.total_steps();
        if (k + 1 < s.curriculum.size()) stop_if_asked(k);
        if (control.stop_after_stages > 0 &&
            k + 1 == static_cast<std::size_t>(control.stop_after_stages) &&
            k + 1 < s.curriculum.size())
            return;  // the partial log stays in train.csv.part for --resume
    }
    if (evals.enabled() && progress_seconds > 0)
        std::fprintf(stderr, "periodic evaluation: training waited %.1f s for it\n",
                     evals.waited_seconds());
    if (root) finish_run(*run.csv, part, out, curves, s, evals.enabled());
}

}  // namespace nav_example
