// maskrl-harvest train: one run of one regime on one map, into an output folder
// (result.json, curve.svg, episodes.csv, agent.mrl).

#include "train.hpp"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <maskrl/blas.hpp>
#include <maskrl/checkpoint.hpp>
#include <maskrl/evaluate.hpp>
#include <maskrl/file_io.hpp>
#include <maskrl/ppo.hpp>
#include <maskrl/training_state.hpp>

#include "../common/cli_values.hpp"
#include "../common/out_folder.hpp"
#include "../common/stop_signals.hpp"
#include "../nav/draw/curves_svg.hpp"
#include "study.hpp"

namespace harvest_example {

namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

/// Episodes averaged for final_return and the threshold test, and the threshold.
constexpr std::size_t window = 10;
constexpr double threshold = 40.0;

/// One training episode: when it ended (environment steps), its return, its invalid actions.
struct Episode {
    long long end_step = 0;
    double episode_return = 0;
    long long invalid = 0;
};

template <class T>
double mean_of_last(const std::vector<Episode>& e, std::size_t n, T Episode::*field) {
    const std::size_t k = std::min(n, e.size());
    double sum = 0;
    for (std::size_t i = e.size() - k; i < e.size(); ++i) sum += static_cast<double>(e[i].*field);
    return k ? sum / static_cast<double>(k) : 0.0;
}

/// h:mm:ss.
std::string duration(double seconds) {
    const long long total = std::llround(std::max(0.0, seconds));
    char text[32];
    std::snprintf(text, sizeof text, "%lld:%02lld:%02lld", total / 3600, total / 60 % 60,
                  total % 60);
    return text;
}

/// A float as the decimal it was written as (0.2, not 0.20000000298023224).
json decimal(float x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.7g", static_cast<double>(x));
    return std::strtod(buf, nullptr);
}

json ppo_json(const maskrl::PpoConfig& c) {
    json out = json::object();
    maskrl::PpoConfig::for_each_field(c, [&](const maskrl::PpoField& f, const auto& v) {
        using T = std::remove_cvref_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::optional<float>>)
            out[std::string(f.name)] = v ? decimal(*v) : json(nullptr);
        else if constexpr (std::is_same_v<T, float>)
            out[std::string(f.name)] = decimal(v);
        else if constexpr (std::is_same_v<T, maskrl::LrSchedule>)
            out[std::string(f.name)] = v == maskrl::LrSchedule::linear ? "linear" : "constant";
        else
            out[std::string(f.name)] = v;
    });
    return out;
}

std::string curve_svg(const std::vector<Episode>& episodes, const RunSettings& s) {
    nav_example::Series each{"episode return", "#9ecae1", {}, {}};
    nav_example::Series rolling{"mean of the last 10", "#08519c", {}, {}};
    nav_example::Series invalid{"invalid actions per episode", "#a50f15", {}, {}};
    double last_window = 0;  // the sum of the last `window` returns, kept as i advances
    for (std::size_t i = 0; i < episodes.size(); ++i) {
        const double x = static_cast<double>(episodes[i].end_step);
        each.x.push_back(x);
        each.y.push_back(episodes[i].episode_return);
        invalid.x.push_back(x);
        invalid.y.push_back(static_cast<double>(episodes[i].invalid));
        last_window += episodes[i].episode_return;
        if (i >= window) last_window -= episodes[i - window].episode_return;
        if (i + 1 >= window) {
            rolling.x.push_back(x);
            rolling.y.push_back(last_window / static_cast<double>(window));
        }
    }
    const std::string heading = "harvest " + std::to_string(s.map_size) + "x" +
                                std::to_string(s.map_size) + ", " +
                                std::string(to_string(s.regime)) + ", seed " +
                                std::to_string(s.seed);
    return nav_example::plot_panels({{"episode return (training)", {each, rolling}},
                                     {"invalid actions per episode (training)", {invalid}}},
                                    heading);
}

/// One line per training episode: the step it ended at, its return, its invalid actions.
std::string episodes_csv(const std::vector<Episode>& episodes) {
    std::string text = "end_step,return,invalid_actions\n";
    char line[96];
    for (const Episode& e : episodes) {
        std::snprintf(line, sizeof line, "%lld,%.17g,%lld\n", e.end_step, e.episode_return,
                      e.invalid);
        text += line;
    }
    return text;
}

/// Where and when train saves its state to be resumed.
struct Checkpointing {
    long long every = 51'200;  ///< steps between checkpoints (0: none)
    std::optional<long long> stop_after;  ///< stop at the first checkpoint at or past this
    bool resume = false;                  ///< continue from OUT/checkpoint.mrl
};

/// The file of an unfinished run's state, removed once the run's outputs are written.
constexpr const char* checkpoint_name = "checkpoint.mrl";

/// The settings that make a run (all but the final evaluation's size), in a command line's
/// order: a resumed run must have them all.
nlohmann::ordered_json run_identity(const RunSettings& s) {
    return {{"map", s.map_size},
            {"regime", std::string(to_string(s.regime))},
            {"penalty", s.regime == Regime::penalty ? decimal(s.penalty) : json(nullptr)},
            {"seed", s.seed},
            {"steps", s.steps},
            {"normalize_observations", s.normalize_observations},
            {"ent_coef", decimal(s.ent_coef)},
            {"policy_head_gain", decimal(s.policy_head_gain)},
            {"per_component_ratio", s.per_component_ratio}};
}

/// What a run has gathered besides the trainer's state: its episodes and running figures.
struct RunProgress {
    std::vector<Episode> episodes;
    std::optional<long long> first_40;
    double kl_sum = 0;
    long long iterations = 0, step_count = 0;
    double train_seconds = 0;  ///< of the earlier sessions, for a resumed run
    /// The kernels of the network products in each session, in order (products_backend(); a
    /// new entry only where a resume found other kernels than the session before)
    std::vector<std::string> products;
};

json progress_json(const RunProgress& p) {
    json episodes = json::array();
    for (const Episode& e : p.episodes) episodes.push_back({e.end_step, e.episode_return, e.invalid});
    return {{"episodes", std::move(episodes)},
            {"first_step_return_40", p.first_40 ? json(*p.first_40) : json(nullptr)},
            {"kl_sum", p.kl_sum},
            {"iterations", p.iterations},
            {"step_count", p.step_count},
            {"train_seconds", p.train_seconds},
            {"products", p.products}};
}

/// Reads progress_json's text; throws maskrl::CheckpointError naming `origin` and the field.
RunProgress parse_progress(const std::string& text, const std::string& origin) {
    const auto fail = [&](const std::string& why) -> void {
        throw maskrl::CheckpointError(origin + " (harvest.progress): " + why);
    };
    RunProgress p;
    try {
        const json j = json::parse(text);
        for (const json& e : j.at("episodes")) {
            if (!e.is_array() || e.size() != 3) fail("an episode is not [end, return, invalid]");
            p.episodes.push_back(
                {e[0].get<long long>(), e[1].get<double>(), e[2].get<long long>()});
        }
        if (!j.at("first_step_return_40").is_null())
            p.first_40 = j.at("first_step_return_40").get<long long>();
        p.kl_sum = j.at("kl_sum").get<double>();
        p.iterations = j.at("iterations").get<long long>();
        p.step_count = j.at("step_count").get<long long>();
        p.train_seconds = j.at("train_seconds").get<double>();
        // checkpoints written before the field: the kernels are unknown
        if (j.contains("products"))
            for (const json& k : j.at("products")) p.products.push_back(k.get<std::string>());
    } catch (const json::exception& e) {
        fail(e.what());
    }
    if (p.iterations < 0 || p.step_count < 0 || !std::isfinite(p.kl_sum) ||
        !std::isfinite(p.train_seconds) || p.train_seconds < 0)
        fail("a negative or non-finite count");
    long long previous = 0;
    for (const Episode& e : p.episodes) {
        if (e.end_step <= previous || e.invalid < 0 || !std::isfinite(e.episode_return))
            fail("episodes not in order, or a negative or non-finite figure");
        previous = e.end_step;
    }
    if (previous != p.step_count) fail("the episodes do not end at the step count");
    return p;
}

/// What train writes in its folder, all at the end, all or none.
constexpr const char* train_outputs[] = {"agent.mrl", "curve.svg", "episodes.csv", "result.json"};

/// Refuses, before any training, an `out` the end could not write: one that cannot be created
/// or written in, an output name there that is not a regular file, or (without `force`) the
/// outputs of an earlier run, which would be replaced.
void check_out_folder(const fs::path& out, bool force, bool resume) {
    std::error_code ec;
    // a run to resume has a folder: a mistyped one is named, not created
    if (resume && !fs::is_directory(out, ec))
        throw maskrl::FileError("--resume: --out " + out.string() +
                                " is not a folder (a run to resume has its checkpoint.mrl there)");
    if (const std::string problem = example_files::unwritable_dir_problem(out); !problem.empty())
        throw maskrl::FileError("--out " + out.string() + ": " + problem);
    for (const char* name : train_outputs) {
        const fs::path path = out / name;
        if (const std::string problem = example_files::unreplaceable_output_problem(path);
            !problem.empty())
            throw maskrl::FileError("--out " + out.string() + ": " + problem);
        // result.json, written last, marks a finished run; the other outputs beside a
        // checkpoint are those of an end that did not complete, and a resume replaces them
        const bool marker = std::string_view(name) == "result.json";
        if (resume && marker && fs::exists(fs::symlink_status(path, ec)))
            throw maskrl::FileError("--out " + out.string() + ": holds " + name +
                                    ": the run there has finished; nothing to resume");
        if (!force && !resume && fs::exists(fs::symlink_status(path, ec)))
            throw maskrl::FileError("--out " + out.string() + ": holds " + name +
                                    " of an earlier run; pass --force to replace its outputs");
    }
    const fs::path checkpoint = out / checkpoint_name;
    if (const std::string problem = example_files::unreplaceable_output_problem(checkpoint);
        !problem.empty())
        throw maskrl::FileError("--out " + out.string() + ": " + problem);
    const bool unfinished = fs::exists(fs::symlink_status(checkpoint, ec));
    if (resume && !unfinished)
        throw maskrl::FileError("--resume: " + checkpoint.string() +
                                " does not exist (a run saves it every --checkpoint-every steps)");
    if (!resume && !force && unfinished)
        throw maskrl::FileError("--out " + out.string() + ": holds " + checkpoint_name +
                                " of an unfinished run; pass --resume to continue it or --force "
                                "to start again");
}

/// Restores trainer and progress from `path`, refusing a file of another run by name.
RunProgress resume_from(const fs::path& path, const RunSettings& s,
                        maskrl::Ppo<maskrl::envs::Harvest>& trainer) {
    const std::string origin = path.string();
    const maskrl::CheckpointSections sections = maskrl::read_checkpoint_file(path);
    nlohmann::ordered_json saved;
    try {
        saved = nlohmann::ordered_json::parse(
            maskrl::require_section(sections, "harvest.run", origin));
    } catch (const json::exception& e) {
        throw maskrl::CheckpointError(origin + " (harvest.run): " + e.what());
    }
    const nlohmann::ordered_json now = run_identity(s);  // kept: items() only refers to it
    for (const auto& [key, value] : now.items()) {
        if (!saved.contains(key) || saved[key] != value)
            throw maskrl::CheckpointError(
                origin + ": its run has " + key + " = " +
                (saved.contains(key) ? saved[key].dump() : std::string("nothing")) +
                ", this command " + value.dump() + " (resume with the run's settings)");
    }
    RunProgress progress = parse_progress(
        maskrl::require_section(sections, "harvest.progress", origin), origin);
    maskrl::restore_training(sections, origin, trainer);
    if (progress.step_count != trainer.total_steps() ||
        progress.iterations != trainer.iterations())
        throw maskrl::CheckpointError(
            origin + ": its episodes end at step " + std::to_string(progress.step_count) +
            " after " + std::to_string(progress.iterations) + " iterations, its trainer at " +
            std::to_string(trainer.total_steps()) + " steps after " +
            std::to_string(trainer.iterations()) + " iterations (a file of two runs)");
    return progress;
}

/// What a run stopped by `sig` at `steps` kept: the checkpoint of `saved_at` steps, or nothing.
std::string stopped_line(int sig, const fs::path& out, long long steps,
                         const std::optional<long long>& saved_at, long long every) {
    const std::string at = "stopped by " + example_signals::name(sig) + " at " +
                           std::to_string(steps) + " steps";
    if (!saved_at)
        return at + ", before its first checkpoint" +
               (every > 0 ? " (one every " + std::to_string(every) + " steps)" : std::string()) +
               ": nothing was kept; run the same command again to start over";
    return at + ": " + (out / checkpoint_name).string() + " holds the run at " +
           std::to_string(*saved_at) + " steps; continue it with the same command and --resume " +
           "(the steps after the checkpoint are trained again, to the same bits)";
}

/// Trains, evaluates and writes `out`/result.json, curve.svg, episodes.csv and agent.mrl;
/// saves checkpoint.mrl on the way as `cp` says, and resumes from it.
void run_train(const RunSettings& s, const fs::path& out, double progress_seconds, bool force,
               const Checkpointing& cp) {
    check_out_folder(out, force, cp.resume);
    // one run per folder at a time: a second is refused, naming the first (checked outputs
    // could otherwise be written by two runs at once, one of them lost)
    const example_files::FolderLock<maskrl::FileError> lock(
        out, "maskrl-harvest train --map " + std::to_string(s.map_size) + " --regime " +
                 std::string(to_string(s.regime)) + " --seed " + std::to_string(s.seed));
    // again under the lock: a run that held it may have finished in between, and its outputs
    // are then those of an earlier run
    check_out_folder(out, force, cp.resume);
    if (force && !cp.resume) {
        // --force starts the folder afresh: an earlier run's outputs left beside this run's
        // checkpoint would make one folder of two runs
        for (const char* name : train_outputs) fs::remove(out / name);
        fs::remove(out / checkpoint_name);
    }
    const maskrl::PpoConfig config = study_config(s);
    maskrl::Ppo<maskrl::envs::Harvest> trainer(training_env(s), config, s.seed);
    RunProgress run;
    if (cp.resume) run = resume_from(out / checkpoint_name, s, trainer);
    std::printf("maskrl-harvest: %dx%d, regime %s, seed %llu, %lld steps; %s; products: %s\n",
                s.map_size, s.map_size, std::string(to_string(s.regime)).c_str(),
                static_cast<unsigned long long>(s.seed), s.steps,
                network_description(s.map_size).c_str(), maskrl::products_backend().c_str());
    if (cp.resume)
        std::printf("resumed at %lld steps (%zu episodes) from %s\n", trainer.total_steps(),
                    run.episodes.size(), (out / checkpoint_name).string().c_str());
    // the same seed gives the same bits on the same build and kernels: a resume on others goes
    // on, and says so (result.json lists every session's kernels)
    const std::string products = maskrl::products_backend();
    if (cp.resume && run.products.empty())
        run.products.push_back("unknown (a checkpoint written before they were recorded)");
    if (cp.resume && !run.products.empty() && run.products.back() != products)
        std::printf("note: the run so far trained with %s products, this session with %s: from "
                    "here the bits differ from a run never stopped\n",
                    run.products.back().c_str(), products.c_str());
    if (run.products.empty() || run.products.back() != products) run.products.push_back(products);
    std::vector<Episode>& episodes = run.episodes;
    std::optional<long long>& first_40 = run.first_40;
    double& kl_sum = run.kl_sum;
    long long& iterations = run.iterations;
    long long& step_count = run.step_count;
    // whole rollouts: what the run will take (the progress line's total)
    const long long planned = (s.steps + rollout_steps - 1) / rollout_steps * rollout_steps;
    // the next checkpoint is due at this step count (kept pending until a rollout ends an
    // episode: then the game is in its reset state, which the file need not hold)
    long long due = cp.every > 0 ? (trainer.total_steps() / cp.every + 1) * cp.every : -1;
    const auto start = std::chrono::steady_clock::now();
    const long long first_step = trainer.total_steps();  // of this session
    // the steps that OUT/checkpoint.mrl holds (none before the first save of a new run)
    std::optional<long long> saved_at;
    if (cp.resume) saved_at = first_step;
    bool waiting_said = false;  // that the checkpoint due cannot be written yet
    auto last_print = start;
    while (trainer.total_steps() < s.steps) {
        const maskrl::IterationStats stats = trainer.iterate();
        // a ratio past e^88 gives an infinite approx_kl while the clipped loss stays finite:
        // the run's mean would be lost (JSON has no infinity), and with it every checkpoint
        if (!std::isfinite(stats.approx_kl))
            throw maskrl::NonFiniteError(
                "iteration " + std::to_string(iterations + 1) + " (at " +
                std::to_string(trainer.total_steps()) + " steps): approx_kl is " +
                std::to_string(stats.approx_kl) + ", the policy diverged; " +
                (saved_at ? (out / checkpoint_name).string() + " holds the run at " +
                                std::to_string(*saved_at) + " steps"
                          : std::string("no checkpoint was written yet")));
        ++iterations;
        kl_sum += stats.approx_kl;
        // one environment: episodes follow each other, so each ends at the running sum
        for (const maskrl::EpisodeRecord& e : stats.episodes) {
            step_count += e.length;
            episodes.push_back({step_count, e.episode_return, e.invalid_actions});
            if (!first_40 && episodes.size() >= window &&
                mean_of_last(episodes, window, &Episode::episode_return) >= threshold)
                first_40 = step_count;
        }
        const auto now = std::chrono::steady_clock::now();
        const double elapsed = std::chrono::duration<double>(now - start).count();
        if (std::chrono::duration<double>(now - last_print).count() >= progress_seconds ||
            trainer.total_steps() >= s.steps) {
            last_print = now;
            const double rate = static_cast<double>(trainer.total_steps() - first_step) / elapsed;
            std::printf("steps %lld / %lld (%.0f %%), %.0f steps/s, ETA %s; return (last 10) "
                        "%.2f, invalid per episode %.1f, approx_kl %.4f\n",
                        trainer.total_steps(), planned,
                        100.0 * static_cast<double>(trainer.total_steps()) /
                            static_cast<double>(planned),
                        rate,
                        duration(static_cast<double>(planned - trainer.total_steps()) / rate)
                            .c_str(),
                        mean_of_last(episodes, window, &Episode::episode_return),
                        mean_of_last(episodes, window, &Episode::invalid), stats.approx_kl);
            std::fflush(stdout);
        }
        if (due > 0 && !waiting_said && trainer.total_steps() >= due + cp.every &&
            step_count != trainer.total_steps()) {
            // one environment, episodes of 200 steps and rollouts of 2048 meet only every
            // 51 200 steps; an episode that ended early (the enemy wiped out) can put them out
            // of step for good (200 and 2048 share a factor of 8 only)
            waiting_said = true;
            std::printf("note: the checkpoint due at %lld steps still waits for a rollout that "
                        "ends with an episode (an episode ended early, and the two may not meet "
                        "again); a stop now keeps %s\n",
                        due,
                        saved_at ? ("the checkpoint at " + std::to_string(*saved_at) + " steps")
                                       .c_str()
                                 : "nothing");
            std::fflush(stdout);
        }
        if (due > 0 && trainer.total_steps() >= due && trainer.total_steps() < s.steps &&
            step_count == trainer.total_steps()) {
            waiting_said = false;
            RunProgress saved = run;
            saved.train_seconds += elapsed;
            maskrl::CheckpointSections sections;
            maskrl::store_training(sections, trainer);
            sections["harvest.run"] = run_identity(s).dump();
            sections["harvest.progress"] = progress_json(saved).dump();
            maskrl::write_checkpoint_file(out / checkpoint_name, sections);
            saved_at = trainer.total_steps();
            std::printf("checkpoint at %lld steps: %s\n", trainer.total_steps(),
                        (out / checkpoint_name).string().c_str());
            std::fflush(stdout);
            due = (trainer.total_steps() / cp.every + 1) * cp.every;
            if (cp.stop_after && trainer.total_steps() >= *cp.stop_after) {
                std::printf("stopped at %lld steps (--stop-after %lld); %s holds the run: "
                            "continue it with --resume\n",
                            trainer.total_steps(), *cp.stop_after,
                            (out / checkpoint_name).string().c_str());
                return;
            }
        }
        // SIGINT or SIGTERM: stop after this iteration (and the checkpoint it was due), unless
        // it was the last, when finishing the run costs only its evaluation
        if (const int sig = example_signals::stop_signal();
            sig != 0 && trainer.total_steps() < s.steps)
            throw example_signals::StoppedBySignal(
                sig, stopped_line(sig, out, trainer.total_steps(), saved_at, cp.every));
    }
    if (cp.stop_after)
        std::printf("--stop-after %lld: no checkpoint fell at or past it before the end, so the "
                    "run finished\n",
                    *cp.stop_after);
    const double train_seconds =
        run.train_seconds +
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    // the final evaluation: sampled, as training acts; the mask removed for `removed`
    const auto evaluate = [&](bool use_mask) {
        return maskrl::evaluate(
            trainer.policy(), training_env(s),
            {.episodes = s.eval_episodes, .seed = s.seed + 1000, .deterministic = false,
             .use_mask = use_mask,
             .observation_normalizer =
                 s.normalize_observations ? &trainer.observation_normalizer() : nullptr});
    };
    const bool removed = s.regime == Regime::removed;
    const maskrl::EvaluationResult eval = evaluate(!removed);
    const double train_return = mean_of_last(episodes, window, &Episode::episode_return);
    const double train_invalid = mean_of_last(episodes, window, &Episode::invalid);
    const auto or_null = [](const std::optional<long long>& v) {
        return v ? json(*v) : json(nullptr);
    };
    json result = {
        {"map", s.map_size},
        {"regime", std::string(to_string(s.regime))},
        {"penalty", s.regime == Regime::penalty ? decimal(s.penalty) : json(nullptr)},
        {"seed", s.seed},
        {"steps", trainer.total_steps()},
        {"network", network_description(s.map_size)},
        {"normalize_observations", s.normalize_observations},
        {"per_component_ratio", s.per_component_ratio},
        {"policy_head_gain", decimal(s.policy_head_gain)},
        {"final_return", removed ? eval.mean_return() : train_return},
        {"final_return_of", removed ? "the evaluation without the mask (mean over its episodes)"
                                    : "training: mean of the last 10 episodes"},
        {"train_final_return", train_return},
        {"first_step_return_40", or_null(first_40)},
        // of the budget asked for, as the study gives it
        {"first_fraction_return_40",
         first_40 ? json(static_cast<double>(*first_40) / static_cast<double>(s.steps))
                  : json(nullptr)},
        {"approx_kl", iterations ? kl_sum / static_cast<double>(iterations) : 0.0},
        {"invalid_per_episode", removed ? eval.reported_invalid_per_episode() : train_invalid},
        {"invalid_per_episode_of",
         removed ? "the evaluation without the mask" : "training: the last 10 episodes"},
        {"evaluation",
         {{"episodes", s.eval_episodes},
          // the penalty's environment has no mask (every action allowed), so none is used
          {"use_mask", !removed && s.regime != Regime::penalty},
          {"mean_return", eval.mean_return()},
          {"invalid_per_episode", eval.reported_invalid_per_episode()},
          {"mask_forbidden_choices_per_episode", eval.invalid_actions_per_episode()}}},
        {"episodes", episodes.size()},
        {"iterations", iterations},
        {"train_seconds", train_seconds},
        {"steps_per_second", static_cast<double>(trainer.total_steps()) / train_seconds},
        // the same seed gives the same bits with the same build on the same kernels: those of
        // each session, in order (one unless a resume found others)
        {"products", run.products},
        {"ppo", ppo_json(config)},
    };
    if (s.regime == Regime::masking) {
        // `removed` trains exactly as `masking` does (same seed, same bits), so a masking run
        // also reports the evaluation without the mask: the comparison then needs no second
        // training for that row (scripts/harvest-summary.py derives it from this block)
        const maskrl::EvaluationResult unmasked = evaluate(false);
        result["evaluation_without_mask"] = {
            {"episodes", s.eval_episodes},
            {"mean_return", unmasked.mean_return()},
            {"invalid_per_episode", unmasked.reported_invalid_per_episode()},
            {"mask_forbidden_choices_per_episode", unmasked.invalid_actions_per_episode()}};
    }
    // the agent: its policy, the observation statistics it acts with, and the map (what
    // `export` needs to rebuild the environment's grid and action space); result.json last,
    // as it marks a finished run (scripts/harvest-comparison.sh skips those)
    maskrl::CheckpointSections agent;
    maskrl::store_policy(agent, trainer.policy());
    if (s.normalize_observations)
        agent["observation_normalizer"] = trainer.observation_normalizer().encode();
    agent["harvest"] = json{{"map", s.map_size},
                            {"regime", std::string(to_string(s.regime))},
                            {"seed", s.seed},
                            {"steps", trainer.total_steps()}}
                           .dump();
    maskrl::StagedFiles files;  // all four or none; result.json marks a finished run
    files.add(out / "agent.mrl", maskrl::encode_checkpoint(agent));
    files.add(out / "curve.svg", curve_svg(episodes, s));
    files.add(out / "episodes.csv", episodes_csv(episodes));
    files.add(out / "result.json", result.dump(2) + "\n");
    files.commit();
    std::error_code ec;  // the run is finished: its state is no longer needed
    fs::remove(out / checkpoint_name, ec);
    std::printf("final_return %.2f, first_step_return_40 %s, approx_kl %.4f, invalid per "
                "episode %.2f; %s in %s\n",
                result["final_return"].get<double>(), or_null(first_40).dump().c_str(),
                result["approx_kl"].get<double>(), result["invalid_per_episode"].get<double>(),
                (out / "result.json").string().c_str(), duration(train_seconds).c_str());
}

}  // namespace

void setup_train(CLI::App& app) {
    struct Flags {
        RunSettings settings;
        std::string regime;
        std::string out;
        double progress = 10;
        bool force = false;
        Checkpointing checkpoints;
    };
    auto flags = std::make_shared<Flags>();
    CLI::App* cmd = app.add_subcommand(
        "train", "train one regime on one map; writes OUT/result.json, OUT/curve.svg, "
                 "OUT/episodes.csv and OUT/agent.mrl (the agent, for export). "
                 "Networks: the study's, a convolutional trunk then 128 ReLU units (4x4: " +
                     network_layers(4) + "; 10x10 and 16x16: " + network_layers(10) +
                     "; 24x24: " + network_layers(24) + ")");
    cmd->add_option("--map", flags->settings.map_size, "map size: 4, 10, 16 or 24")
        ->required()
        ->check(example_cli::one_of({4, 10, 16, 24}));
    cmd->add_option("--regime", flags->regime,
                    "masking: trained and evaluated with the mask; naive: sampled with the "
                    "mask, log-probabilities without it; penalty: no mask, --penalty per "
                    "invalid action; removed: trained with the mask, evaluated without it")
        ->required()
        ->check(CLI::IsMember({"masking", "naive", "penalty", "removed"}));
    CLI::Option* penalty =
        cmd->add_option("--penalty", flags->settings.penalty,
                        "reward per invalid action, <= 0 (the study: 0, -0.01, -0.1, -1); "
                        "--regime penalty only")
            ->check(example_cli::finite_float_in(-1e6, 0))
            ->capture_default_str();
    cmd->add_option("--seed", flags->settings.seed, "training seed")
        ->required()
        ->check(example_cli::seed_value);
    cmd->add_option("--steps", flags->settings.steps,
                    "environment steps, more than one 2048-step rollout (whole rollouts: "
                    "rounded up); the learning rate decays to 0 at the budget's end, so the "
                    "last rollout's update has rate 0")
        ->check(example_cli::whole_in(rollout_steps + 1, 1LL << 40,
                                      "one rollout trains nothing (its update has learning "
                                      "rate 0); give at least two"))
        ->capture_default_str();
    cmd->add_option("--out", flags->out, "output folder (created if absent)")->required();
    cmd->add_flag("--force", flags->force,
                  "replace the outputs of an earlier run in --out (without it they are refused "
                  "before training)");
    cmd->add_option("--eval-episodes", flags->settings.eval_episodes,
                    "episodes of the final evaluation")
        ->check(example_cli::whole_in(1, 100000))
        ->capture_default_str();
    cmd->add_option("--ent-coef", flags->settings.ent_coef,
                    "entropy bonus weight (the study's setting 0.01); negative values penalise "
                    "entropy, as the sign of the study's code does (-0.01 imitates it)")
        ->check(example_cli::finite_float_in(-1, 1))
        ->capture_default_str();
    cmd->add_option("--policy-head-gain", flags->settings.policy_head_gain,
                    "orthogonal gain of the policy head's initial weights, in (0, 10] (the "
                    "library's 0.01; PyTorch's default initialisation, which the study's code "
                    "keeps, has the scale of a gain of 0.6 to 0.8 here)")
        ->check(example_cli::positive_up_to(10))
        ->capture_default_str();
    cmd->add_flag("--per-component-ratio", flags->settings.per_component_ratio,
                  "clip each action component's probability ratio on its own and average the "
                  "components' surrogates, as the study's code does (PpoConfig::"
                  "per_component_ratio; the library's default clips the whole action's ratio)");
    cmd->add_flag("!--no-normalize-observations", flags->settings.normalize_observations,
                  "feed the raw observation planes (the study normalises them by a running "
                  "mean and variance, clipped at +-10)");
    cmd->add_option("--progress", flags->progress, "seconds between progress lines")
        ->check(example_cli::progress_seconds_value)
        ->capture_default_str();
    cmd->add_option("--checkpoint-every", flags->checkpoints.every,
                    "steps between saves of the run's state to OUT/checkpoint.mrl, 0 for none "
                    "(a save waits for a rollout that ends an episode: with 200-step episodes "
                    "and 2048-step rollouts, every 51200 steps); removed once the run is done")
        ->check(example_cli::whole_in(0, 1LL << 40))
        ->capture_default_str();
    cmd->add_flag("--resume", flags->checkpoints.resume,
                  "continue the unfinished run in --out from its checkpoint.mrl, with the "
                  "same settings (a different one is refused by name); the same bits as a run "
                  "never stopped");
    CLI::Option* stop_after =
        cmd->add_option("--stop-after", flags->checkpoints.stop_after,
                        "stop, leaving the run to --resume, at the first checkpoint at or past "
                        "this many steps")
            ->check(example_cli::whole_in(1, 1LL << 40));
    cmd->callback([flags, penalty, stop_after] {
        if (stop_after->count() > 0 && flags->checkpoints.every == 0)
            throw CLI::ValidationError("--stop-after", "needs checkpoints (--checkpoint-every "
                                                       "0 saves none)");
        // the run would end first, and the flag be ignored
        if (stop_after->count() > 0 && *flags->checkpoints.stop_after >= flags->settings.steps)
            throw CLI::ValidationError(
                "--stop-after", std::to_string(*flags->checkpoints.stop_after) +
                                    " is not below --steps " +
                                    std::to_string(flags->settings.steps) +
                                    ": the run ends before it could stop there");
        if (flags->checkpoints.resume && flags->force)
            throw CLI::ValidationError("--resume", "cannot be combined with --force");
        RunSettings s = flags->settings;
        for (const Regime r : {Regime::masking, Regime::naive, Regime::penalty, Regime::removed})
            if (to_string(r) == flags->regime) s.regime = r;
        if (penalty->count() > 0 && s.regime != Regime::penalty)
            throw CLI::ValidationError("--penalty", "applies to --regime penalty only, not " +
                                                        flags->regime);
        if (s.penalty == 0) s.penalty = 0;  // "-0" is the penalty 0, and is written as such
        run_train(s, flags->out, flags->progress, flags->force, flags->checkpoints);
    });
}

}  // namespace harvest_example
