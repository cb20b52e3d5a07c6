// `maskrl-nav train`'s loop: the one translation unit that instantiates Ppo<NavEnv> and
// RecurrentPpo<NavEnv> (train.hpp declares train()).
#include "train.hpp"

namespace nav_example {

/// Resets every copy at a stage's start (and, with memory, forgets every copy's state).
static void reset_copies(maskrl::Ppo<NavEnv>& trainer) { trainer.envs().reset(); }
static void reset_copies(maskrl::RecurrentPpo<NavEnv>& trainer) { trainer.reset_copies(); }

template <class Trainer>
void run_training(Trainer& trainer, const TrainSettings& s, const fs::path& out,
                  double progress_seconds, const TrainControl& control);

void train(const TrainSettings& s, const fs::path& out, double progress_seconds,
           const TrainControl& control) {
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

/// The one line of a run stopped by `sig` at `steps` steps (stage `stage` of `stages` under
/// way), `stages_done` of them checkpointed.
static std::string stopped_line(int sig, const fs::path& out, long long steps, std::size_t stage,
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

/// train()'s loop with either trainer.
template <class Trainer>
void run_training(Trainer& trainer, const TrainSettings& s, const fs::path& out,
                  double progress_seconds, const TrainControl& control) {
    const bool root = is_root(control.ranks);
    const long long total = s.total_steps();
    TrainingCurves curves;
    std::size_t first_stage = 0;
    std::string run_id;  // run_id_of_settings; empty when resuming a run from before run ids
    const fs::path csv_path = out / "train.csv";
    const std::string part = csv_path.string() + ".part";
    std::string kept_rows;
    if (control.resume) {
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
        first_stage = stages_done.get<std::size_t>();
        // the folder's other files must be this run's (files from before run ids have none)
        run_id = run_id_of(meta, agent.string() + " (meta)");
        if (!run_id.empty() && root) {
            const fs::path config = out / "config.json";
            if (std::error_code ec; fs::exists(fs::symlink_status(config, ec))) {
                const std::string text = maskrl::read_regular_file(config, max_json_bytes,
                                                                   config.string());
                require_same_run(config.string(),
                                 run_id_of(parse_json_limited(text, config.string()),
                                           config.string()),
                                 run_id, agent.string());
            }
        }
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
        kept_rows = log_rows_up_to(part, trainer.total_steps(), s.curriculum.size(), curves,
                                   run_id, agent.string());
    }
    if (!control.resume && root) {
        // the trainer exists, so the settings are good: this run's files replace an earlier
        // run's (the command refuses them without --force). Every file of that run goes before
        // the first of this one is written, so a run stopped at any moment leaves no mix of
        // two runs behind (with no agent.mrl yet, --resume refuses the folder)
        for (const char* stale : run_file_names) {
            std::error_code ec;
            if (!fs::remove(out / stale, ec) && ec)
                throw maskrl::CheckpointError((out / stale).string() +
                                              ": cannot remove the earlier run's file (" +
                                              ec.message() + ")");
        }
        run_id = run_id_of_settings(s);
        json config = to_json(s);
        config["run_id"] = run_id;
        write_text_file(out / "config.json", json_file_text(config));
    }
    const std::string id_field = run_id.empty() ? "" : "," + run_id;  // a log row's last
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
    double best_eval = control.resume && root ? best_periodic_success(out / "best.mrl", run_id,
                                                                      (out / "agent.mrl").string())
                                              : -1.0;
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
        for (const auto& line : pending) csv->write(line + id_field + "\n");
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
            json meta = agent_metadata(s, stages_done, r.total_steps, run_id);
            meta["periodic_eval"] = {{"success_rate", r.success_rate},
                                     {"episodes", r.episodes},
                                     {"seed", pe.seed},
                                     {"total_steps", r.total_steps}};
            sections["meta"] = meta.dump();
            maskrl::write_checkpoint_file(out / "best.mrl", sections);
        }
    };

    if (progress_seconds > 0)
        std::fprintf(stderr,
                     "training %s policy with %s network products (%s), %d learner thread(s)\n",
                     s.policy == PolicyKind::gru ? "a GRU" : "an MLP",
                     std::string(maskrl::to_string(s.ppo.precision)).c_str(),
                     maskrl::products_backend().c_str(), s.ppo.learner_threads);
    EpisodeWindow window(s.rolling_window);
    const auto start = std::chrono::steady_clock::now();
    auto last_print = start;
    const long long start_steps = trainer.total_steps();
    long long checkpoint_steps = start_steps;  // of the last checkpoint (on --resume, its own)
    // SIGINT / SIGTERM (polled between iterations; under MPI the signals keep their default)
    const auto stop_if_asked = [&](std::size_t stage) {
        if (const int sig = stop_signal(); sig != 0 && !control.ranks)
            throw StoppedBySignal(sig, stopped_line(sig, out, trainer.total_steps(), stage + 1,
                                                    s.curriculum.size(), stages_done,
                                                    checkpoint_steps));
    };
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
                csv->write(row + id_field + "\n");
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
            // the iteration that ends a stage goes on to write its checkpoint first
            if (trainer.total_steps() < stage_end(s, k)) stop_if_asked(k);
        }
        // the log and best.mrl are complete up to the checkpoint before it is written
        finish_eval(true);
        stages_done = static_cast<int>(k + 1);
        maskrl::CheckpointSections sections;
        maskrl::store_training(sections, trainer);  // every rank: it gathers their generators
        sections["meta"] =
            agent_metadata(s, static_cast<int>(k + 1), trainer.total_steps(), run_id).dump();
        if (root) {
            maskrl::write_checkpoint_file(out / "agent.mrl", sections);
            std::fprintf(stderr,
                         "stage %zu done at %lld steps: success %s over the last %d "
                         "episodes; checkpoint %s\n",
                         k + 1, trainer.total_steps(), percent(window.success_rate()).c_str(),
                         s.rolling_window, (out / "agent.mrl").c_str());
        }
        checkpoint_steps = trainer.total_steps();
        if (k + 1 < s.curriculum.size()) stop_if_asked(k);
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
