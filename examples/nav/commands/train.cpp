// maskrl-nav train: PPO through the curriculum into an output folder, or --resume one.

#include "train.hpp"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <maskrl/training_memory.hpp>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "commands/commands.hpp"
#include "commands/options.hpp"
#include "files.hpp"
#include "parallel.hpp"
#include "settings.hpp"

namespace nav_example {

namespace {

struct TrainOptions {
    std::string mask = "advanced", preset = "quick", config, out, resume, precision = "fp32";
    std::uint64_t seed = 1;
    long long steps = 0;
    bool force = false, list_settings = false;
    double progress = 10;
    int stop_after = 0;
    int learner_threads = 1;
    long long eval_every = 0;
    std::uint64_t eval_seed = 0;
    int eval_maps_per_set = 10;
    std::string reward;
    int decision_steps = 1;
    std::vector<const CLI::Option*> run_settings;  // the flags --resume refuses (setup_train)
    bool stall_escape = false;
    std::string policy = "mlp";
    std::string contact, physics;
};

/// The seed of the evaluation protocol that docs/RESULTS.md reports (scripts/reproduce.sh).
constexpr std::uint64_t protocol_eval_seed = 20261212;

/// Prints PpoConfig's table: each field's name, default, range and meaning.
void list_settings() {
    const maskrl::PpoConfig defaults;
    std::printf("PpoConfig fields (the \"ppo\" object of --config; sb3's names):\n");
    maskrl::PpoConfig::for_each_field(defaults, [](const maskrl::PpoField& f, const auto& v) {
        using T = std::remove_cvref_t<decltype(v)>;
        if (owned_by_lr_plan(f.name)) return;
        std::string value;
        if constexpr (std::is_same_v<T, std::optional<float>>)
            value = v ? std::to_string(*v) : "null";
        else if constexpr (std::is_same_v<T, bool>)
            value = v ? "true" : "false";
        else
            value = nlohmann::json(v).dump();
        const std::string range = std::is_same_v<T, bool> ? "true or false" : f.range.describe();
        std::printf("  %-22s default %-10s %s\n  %-22s %.*s\n", std::string(f.name).c_str(),
                    value.c_str(), range.c_str(), "", static_cast<int>(f.help.size()),
                    f.help.data());
    });
    std::printf(
        "The learning-rate schedule comes from \"lr_plan\" (constant, linear or "
        "per-stage) and the curriculum.\n");
}

/// Refuses before training what would otherwise end in bad_alloc: settings whose buffers need
/// more than the machine's memory (or ulimit -v).
void check_run_memory(const TrainSettings& settings, const TrainOptions& o) {
    try {
        const auto space = maskrl::ActionSpace::discrete(NavEnv::action_count);
        const maskrl::RecurrentShape gru{
            .hidden = settings.gru.hidden,
            .networks = int{settings.gru.actor_recurrent} + int{settings.gru.critic_recurrent},
            .sequence_length = settings.gru.sequence_length};
        maskrl::check_training_memory(
            settings.policy == PolicyKind::gru
                ? maskrl::estimate_recurrent_training_memory(NavEnv::observation_size, space,
                                                             settings.ppo, gru, sizeof(NavEnv))
                : maskrl::estimate_training_memory(NavEnv::observation_size, space,
                                                   settings.ppo, sizeof(NavEnv)),
            settings.ppo);
    } catch (const std::invalid_argument& e) {
        throw UsageError((o.config.empty() ? std::string("settings") : "--config " + o.config) +
                         ": " + e.what());
    }
}

/// A new run's settings: the preset, then the --config file, then the flags given.
TrainSettings settings_of_flags(const TrainOptions& o, const CLI::App& cmd) {
    std::optional<TrainSettings> settings = preset_by_name(o.preset);
    if (!settings) throw UsageError("--preset: '" + o.preset + "' is not " + preset_names);
    // an empty --config "" is refused by name, not taken for no config
    if (cmd.count("--config") > 0)
        apply_json(read_json_file(o.config), o.config, *settings);
    // flags given on the command line win over the config file
    if (cmd.count("--seed") > 0) settings->seed = o.seed;
    if (cmd.count("--mask") > 0) settings->mask = parse_mask_option(o.mask);
    if (o.steps > 0) {
        scale_curriculum(*settings, o.steps);
        if (settings->total_steps() > o.steps)  // each stage is at least one rollout
            std::fprintf(stderr,
                         "note: --steps %lld: every stage is whole rollouts of %lld steps, "
                         "at least one, so the curriculum totals %lld steps\n",
                         o.steps,
                         static_cast<long long>(settings->ppo.n_steps) * settings->ppo.n_envs,
                         settings->total_steps());
    }
    if (cmd.count("--precision") > 0) {
        const auto p = maskrl::parse_precision(o.precision);
        if (!p) throw UsageError("--precision: '" + o.precision + "' is not fp32 or bf16");
        settings->ppo.precision = *p;
    }
    if (!o.reward.empty()) {
        // the collision weight stays the preset's (the quick preset's is 10)
        const double collision = settings->reward.collision;
        if (o.reward == "authors")
            settings->reward = maskrl::envs::nav::RewardWeights::training();
        else if (o.reward == "progress")
            settings->reward = maskrl::envs::nav::RewardWeights::progress_shaping();
        else
            throw UsageError("--reward: '" + o.reward + "' is not authors or progress");
        settings->reward.collision = collision;
    }
    if (cmd.count("--policy") > 0) {
        const auto kind = parse_policy_kind(o.policy);
        if (!kind) throw UsageError("--policy: '" + o.policy + "' is not mlp or gru");
        settings->policy = *kind;
    }
    if (cmd.count("--decision-steps") > 0) settings->decision_steps = o.decision_steps;
    if (o.stall_escape) settings->stall_escape = true;
    if (cmd.count("--contact") > 0) settings->contact = parse_contact_option(o.contact, {});
    if (cmd.count("--physics") > 0) settings->physics = parse_physics_option(o.physics);
    if (cmd.count("--eval-every") > 0) settings->periodic_eval.every = o.eval_every;
    if (cmd.count("--eval-seed") > 0) settings->periodic_eval.seed = o.eval_seed;
    if (cmd.count("--eval-maps-per-set") > 0)
        settings->periodic_eval.maps_per_set = o.eval_maps_per_set;
    if (settings->periodic_eval.every > 0 && settings->periodic_eval.seed == protocol_eval_seed)
        std::fprintf(stderr,
                     "warning: the periodic evaluation uses seed %llu, the 600-map "
                     "protocol's: best.mrl is then chosen on the maps it is tested on\n",
                     static_cast<unsigned long long>(protocol_eval_seed));
    return *settings;
}

void run_train(const TrainOptions& o, const CLI::App& cmd) {
    if (o.list_settings) return list_settings();
    if (o.resume.empty() == o.out.empty())
        throw UsageError("train needs exactly one of --out DIR or --resume DIR");
    std::optional<TrainSettings> settings;
    const TrainControl control{.resume = !o.resume.empty(),
                               .stop_after_stages = o.stop_after,
                               .ranks = parallel_ranks()};
    const fs::path out(control.resume ? o.resume : o.out);
    if (control.resume) {
        for (const CLI::Option* setting : o.run_settings)
            if (setting->count() > 0)
                throw UsageError(setting->get_name() +
                                 " cannot be combined with --resume "
                                 "(the run continues with its recorded settings)");
        if (std::error_code ec; fs::is_regular_file(out, ec))
            throw UsageError("--resume " + out.string() +
                             ": is a file; --resume takes the run's folder (the one holding "
                             "agent.mrl)");
        if (std::error_code ec; fs::is_directory(out, ec) &&
                                !fs::exists(fs::symlink_status(out / "agent.mrl", ec)) &&
                                fs::exists(fs::symlink_status(out / "config.json", ec)))
            throw UsageError("--resume " + out.string() +
                             ": holds no checkpoint (agent.mrl) yet: the run stopped before "
                             "its first stage ended; start it again with --out " +
                             out.string() + " --force");
        settings = settings_of_checkpoint(out / "agent.mrl");
    } else {
        settings = settings_of_flags(o, cmd);
    }
    if (settings->ppo.precision == maskrl::Precision::bf16)
        if (const std::string why = maskrl::bf16_unavailable_reason(); !why.empty())
            throw UsageError(why);
    // the thread count never changes the result, so it may differ on --resume
    if (cmd.count("--learner-threads") > 0) {
        settings->ppo.learner_threads = o.learner_threads;
    } else if (const maskrl::Reducer* r = parallel_ranks()) {
        // the ranks on this machine share its cores (Open MPI says how many there are)
        const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
        const int here = local ? std::max(1, std::atoi(local)) : r->size();
        settings->ppo.learner_threads = std::max(1, settings->ppo.learner_threads / here);
    }
    check_gru_limits(*settings, parallel_ranks() != nullptr);
    if (settings->policy == PolicyKind::gru) {
        // recurrent training runs on one thread
        if (cmd.count("--learner-threads") > 0 && o.learner_threads != 1)
            throw UsageError("--learner-threads " + std::to_string(o.learner_threads) +
                             ": a GRU policy trains on one thread (give 1 or leave it out)");
        settings->ppo.learner_threads = 1;
    }
    const std::string flag = control.resume ? "--resume" : "--out";
    // under MPI rank 0 alone owns the folder; the others wait until it has it
    maskrl::Reducer* const ranks = parallel_ranks();
    std::optional<FolderLock> lock;
    if (is_root(ranks)) {
        require_writable_dir(out, flag);
        lock.emplace(out, "maskrl-nav train, started " + utc_now(), flag);
        // what a run writes into its folder: a link or special file there is refused now, not
        // after the training, and without --force an earlier run's files are not replaced
        // (rank 0's check alone: the others would race with its first writes)
        require_replaceable_outputs(out, run_file_names, flag);
        if (!control.resume && !o.force)
            for (const char* name : run_file_names)
                if (std::error_code ec; fs::exists(fs::symlink_status(out / name, ec)))
                    throw UsageError("--out " + out.string() + " already holds " + name +
                                     " of an earlier run; pass --force to replace that run, "
                                     "or --resume to continue it");
    }
    if (ranks) (void)ranks->all_gather({});
    check_run_memory(*settings, o);
    const auto t0 = std::chrono::steady_clock::now();
    train(*settings, out, o.progress, control);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!is_root(ranks)) return;
    if (control.stop_after_stages > 0 &&
        static_cast<std::size_t>(control.stop_after_stages) < settings->curriculum.size()) {
        std::printf("stopped after stage %d of %zu in %s: %s (continue with --resume %s)\n",
                    control.stop_after_stages, settings->curriculum.size(),
                    format_duration(secs).c_str(), (out / "agent.mrl").c_str(), out.c_str());
        return;
    }
    std::printf("trained %s-mask agent (%s preset, seed %llu) in %s: %s\n",
                std::string(maskrl::envs::nav::to_string(settings->mask)).c_str(),
                settings->preset.c_str(), static_cast<unsigned long long>(settings->seed),
                format_duration(secs).c_str(), (out / "agent.mrl").c_str());
}

}  // namespace

void setup_train(CLI::App& app) {
    auto o = std::make_shared<TrainOptions>();
    auto* cmd = app.add_subcommand("train", "train an agent through the curriculum");
    // the flags that set up a run: refused with --resume, which continues with the recorded ones
    const auto run_setting = [&o](CLI::Option* option) { o->run_settings.push_back(option); };
    run_setting(cmd->add_option("--mask", o->mask, "action mask: none, simple or advanced")
        ->capture_default_str());
    run_setting(cmd->add_option("--preset", o->preset,
                    "quick (ours), paper (the authors') or tuned (ours, beyond the paper: a "
                    "decision every 4 steps, 256 x 256 networks, 1 M decisions, the stall escape "
                    "outside training)")
        ->capture_default_str());
    run_setting(cmd->add_option("--seed", o->seed, "training seed")->check(seed_value)->capture_default_str());
    cmd->add_option("--out", o->out, "output directory");
    cmd->add_option("--resume", o->resume,
                    "continue the interrupted run in this directory from its last checkpoint "
                    "(its recorded settings; other setting flags are refused)");
    cmd->add_option("--stop-after-stages", o->stop_after,
                    "stop after this many curriculum stages (continue with --resume)")
        ->check(CLI::Range(1, 64));
    run_setting(cmd->add_option("--config", o->config, "JSON file overriding any setting"));
    run_setting(cmd->add_option("--steps", o->steps, "total steps (the curriculum is scaled to it)")
        ->check(CLI::Range(1LL, 1LL << 40)));
    cmd->add_option("--learner-threads,--matmul-threads", o->learner_threads,
                    "threads for the network products and Adam (default: the preset's, 1 for "
                    "quick, every core for paper; results do not depend on it)")
        ->check(CLI::Range(1, 256));
    run_setting(cmd->add_option("--precision", o->precision,
                    "network products: fp32, or bf16 (oneDNN, where the CPU has bf16 "
                    "instructions; the shapes where it pays)")
        ->capture_default_str());
    run_setting(cmd->add_option("--eval-every", o->eval_every,
                    "evaluate the policy every this many steps on a fixed set of maps (on a "
                    "thread of its own), log it in train.csv and curves.svg, keep the best as "
                    "best.mrl (0: never)")
        ->check(CLI::Range(0LL, 1LL << 40)));
    run_setting(cmd->add_option("--eval-seed", o->eval_seed,
                    "seed of the periodic evaluation's maps (default 4000037; keep it apart from "
                    "the seed of the final evaluation)")
        ->check(seed_value));
    run_setting(cmd->add_option("--eval-maps-per-set", o->eval_maps_per_set,
                    "maps per set of the periodic evaluation (6 sets; default 10)")
        ->check(CLI::Range(1, 1000)));
    run_setting(cmd->add_option("--reward", o->reward,
                    "training reward: authors (their five terms; the default), or progress "
                    "(potential-based progress shaping and a step cost in place of the distance "
                    "and angle terms, sensor weight 1; docs/nav-env.md); the collision weight "
                    "stays the preset's"));
    run_setting(cmd->add_option("--decision-steps", o->decision_steps,
                    "simulator steps (32 ms) per decision: the action, then keep speeds while "
                    "the mask allows the action (1: the authors'; evaluation uses the agent's)")
        ->check(CLI::Range(1, max_decision_steps)));
    run_setting(cmd->add_flag("--stall-escape", o->stall_escape,
                  "train with the stall escape on top of the mask (ours: a robot whose wheels "
                  "turn but which has not moved in 31 steps may do anything but carry on)"));
    run_setting(cmd->add_option("--contact", o->contact,
                    "the kinematic model's contact: axes (the first model, the default: slides "
                    "along the arena's axes) or rigid (along each contact's normal and tangent; "
                    "docs/nav-env.md)"));
    run_setting(cmd->add_option("--physics", o->physics,
                    "robot model: kinematic (ours, the default) or ode (rigid bodies in the Open "
                    "Dynamics Engine, as in the authors' Webots world; where maskrl-nav was "
                    "built with it)"));
    run_setting(cmd->add_option("--policy", o->policy,
                    "mlp (Maskable PPO) or gru (recurrent Maskable PPO: a GRU in front of the "
                    "actor and critic, its shape in the config's \"gru\" object; one thread, "
                    "fp32)")
        ->capture_default_str());
    cmd->add_flag("--force", o->force,
                  "replace an earlier run in --out (its agent, best.mrl, config, log and curves)");
    cmd->add_option("--progress", o->progress, "seconds between progress lines (0: none)")
        ->check(progress_seconds_value)
        ->capture_default_str();
    cmd->add_flag("--list-settings", o->list_settings,
                  "print every PPO setting of --config files (default, range, meaning) and exit");
    cmd->callback([o, cmd] { run_train(*o, *cmd); });
}

}  // namespace nav_example
