// maskrl-nav: train, evaluate and draw the paper's robot-navigation agent.
#include <CLI/CLI.hpp>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <maskrl/envs/nav/svg.hpp>

#include "evaluate.hpp"
#include "search.hpp"
#include "settings.hpp"
#include "train.hpp"

namespace fs = std::filesystem;
using namespace nav_example;

namespace {

/// Seeds are whole numbers in 0 .. 2^64 - 1. (CLI11 alone would wrap "-1" round to 2^64 - 1.)
const CLI::Validator seed_value(
    [](std::string& text) -> std::string {
        std::uint64_t value = 0;
        const char* end = text.data() + text.size();
        const auto [ptr, ec] = std::from_chars(text.data(), end, value);
        if (text.empty() || text[0] == '-' || text[0] == '+' || ec != std::errc() || ptr != end)
            return "seed '" + text + "' is not a whole number in 0..18446744073709551615";
        return {};
    },
    "SEED");

/// A user error: printed as one line, exit status 1.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// Creates `dir` if needed and checks that files can be written in it.
void require_writable_dir(const fs::path& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir))
        throw UsageError("--out " + dir.string() + ": cannot create the directory" +
                         (ec ? " (" + ec.message() + ")" : ""));
    const fs::path probe = dir / ".maskrl-write-test";
    { std::ofstream(probe) << "x"; }
    if (!fs::exists(probe)) throw UsageError("--out " + dir.string() + ": directory is not writable");
    fs::remove(probe, ec);
}

json read_json_file(const fs::path& path) {
    std::ifstream in(path);
    if (!in) throw UsageError("--config " + path.string() + ": cannot open");
    try {
        return json::parse(in);
    } catch (const json::parse_error& e) {
        throw UsageError("--config " + path.string() + ": not valid JSON (" + e.what() + ")");
    }
}

struct LoadedAgent {
    maskrl::ActorCritic policy;
    MaskKind mask = MaskKind::advanced;
    json meta;
};

LoadedAgent load_agent(const fs::path& path) {
    const auto sections = maskrl::read_checkpoint_file(path);
    LoadedAgent a;
    a.policy = maskrl::load_policy(sections, path.string(), maskrl::nav::NavEnv::observation_size,
                                   maskrl::nav::NavEnv::action_count);
    const auto it = sections.find("meta");
    if (it == sections.end()) throw maskrl::CheckpointError(path.string() + ": no 'meta' section");
    try {
        a.meta = json::parse(it->second);
        const auto mask = maskrl::nav::parse_mask_kind(a.meta.at("mask").get<std::string>());
        if (!mask) throw std::runtime_error("unknown mask");
        a.mask = *mask;
    } catch (const std::exception& e) {
        throw maskrl::CheckpointError(path.string() + ": bad metadata (" + e.what() + ")");
    }
    return a;
}

/// The shipped agent: models/nav-advanced.mrl from the working directory, else from the source
/// tree this program was built from.
std::string default_agent_path() {
    const fs::path local = "models/nav-advanced.mrl";
#ifdef MASKRL_SOURCE_DIR
    if (!fs::exists(local) && fs::exists(fs::path(MASKRL_SOURCE_DIR) / local))
        return (fs::path(MASKRL_SOURCE_DIR) / local).string();
#endif
    return local.string();
}

Denial parse_denial(const std::string& deny_ds, bool no_touch) {
    Denial d;
    d.touch = no_touch;
    if (deny_ds.empty()) return d;
    if (deny_ds == "all") {
        d.all_sonars = true;
        return d;
    }
    if (deny_ds == "half") {
        d.random_half = true;
        return d;
    }
    std::stringstream ss(deny_ds);
    std::string item;
    while (std::getline(ss, item, ',')) {
        std::size_t used = 0;
        int i = -1;
        try {
            i = std::stoi(item, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used != item.size() || item.empty() || i < 0 || i >= maskrl::nav::sonar_count)
            throw UsageError("--deny-ds: '" + item + "' is not a sensor index in 0..12 (or use " +
                             "all / half)");
        d.sonars.push_back(i);
    }
    return d;
}

MaskKind parse_mask_option(const std::string& name) {
    const auto m = maskrl::nav::parse_mask_kind(name);
    if (!m) throw UsageError("--mask: '" + name + "' is not none, simple or advanced");
    return *m;
}

/// The agent's policy (none for an empty path) and the mask to evaluate with: `mask_option`
/// if given, else the agent's own, else the advanced mask.
std::optional<maskrl::ActorCritic> policy_and_mask(const std::string& agent_path,
                                                   const std::string& mask_option,
                                                   EvalOptions& o) {
    std::optional<maskrl::ActorCritic> policy;
    if (!agent_path.empty()) {
        LoadedAgent a = load_agent(agent_path);
        policy = std::move(a.policy);
        o.mask = a.mask;
    }
    if (!mask_option.empty()) o.mask = parse_mask_option(mask_option);
    return policy;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"maskrl-nav: Maskable PPO for a differential-drive robot with 13 sonars and a "
                 "bumper (Tsampazis et al.), in maskrl's kinematic simulator"};
    app.require_subcommand(1);

    // ---- train ----
    auto* train_cmd = app.add_subcommand("train", "train an agent through the curriculum");
    std::string mask_name = "advanced", preset_name = "quick", config_path;
    std::uint64_t seed = 1;
    long long steps = 0;
    std::string out_dir;
    bool force = false;
    double progress = 10;
    train_cmd->add_option("--mask", mask_name, "action mask: none, simple or advanced")
        ->capture_default_str();
    train_cmd->add_option("--preset", preset_name, "quick (ours) or paper (the authors')")
        ->capture_default_str();
    train_cmd->add_option("--seed", seed, "training seed")->check(seed_value)->capture_default_str();
    train_cmd->add_option("--out", out_dir, "output directory");
    std::string resume_dir;
    int stop_after = 0;
    train_cmd->add_option("--resume", resume_dir,
                          "continue the interrupted run in this directory from its last "
                          "checkpoint (its recorded settings; other setting flags are refused)");
    train_cmd->add_option("--stop-after-stages", stop_after,
                          "stop after this many curriculum stages (continue with --resume)")
        ->check(CLI::Range(1, 64));
    train_cmd->add_option("--config", config_path, "JSON file overriding any setting");
    train_cmd->add_option("--steps", steps, "total steps (the curriculum is scaled to it)")
        ->check(CLI::Range(1LL, 1LL << 40));
    int matmul_threads = 1;
    train_cmd->add_option("--matmul-threads", matmul_threads,
                          "threads for the network products and Adam (default: the preset's, "
                          "1 for quick, every core for paper; results do not depend on it)")
        ->check(CLI::Range(1, 256));
    train_cmd->add_flag("--force", force, "overwrite an existing agent in --out");
    train_cmd->add_option("--progress", progress, "seconds between progress lines (0: none)")
        ->check(CLI::Range(0.0, 1e6))
        ->capture_default_str();

    // ---- eval ----
    auto* eval_cmd = app.add_subcommand("eval", "evaluate on the 600-map protocol");
    std::string agent_path, policy_name, eval_mask, deny_ds, eval_out;
    std::uint64_t eval_seed = 0;
    int per_set = 100, threads = 2;
    bool no_touch = false, deterministic = false;
    auto* agent_opt = eval_cmd->add_option("--agent", agent_path, "trained agent (.mrl)");
    auto* policy_opt = eval_cmd->add_option("--policy", policy_name, "random: uniform over "
                                            "allowed actions (the paper's mask-only ablation)");
    agent_opt->excludes(policy_opt);
    eval_cmd->add_option("--mask", eval_mask, "mask (default: the agent's own; random: advanced)");
    eval_cmd->add_option("--seed", eval_seed, "evaluation seed (fixes the 600 maps)")->required()->check(seed_value);
    eval_cmd->add_option("--episodes-per-set", per_set, "episodes per set (6 sets)")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    eval_cmd->add_option("--deny-ds", deny_ds, "deny distance sensors: all, half or I,J,...");
    eval_cmd->add_flag("--no-touch", no_touch, "deny the touch sensors");
    eval_cmd->add_flag("--deterministic", deterministic, "take the most probable action");
    eval_cmd->add_option("--threads", threads, "threads stepping environments")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    eval_cmd->add_option("--out", eval_out, "output directory")->required();
    double eval_progress = 5;
    eval_cmd->add_option("--progress", eval_progress, "seconds between progress lines (0: none)")
        ->check(CLI::Range(0.0, 1e6))
        ->capture_default_str();

    // ---- render ----
    auto* render_cmd = app.add_subcommand("render", "draw one evaluation map (and a trajectory)");
    int render_set = 0, render_index = 0;
    std::uint64_t render_seed = 0;
    std::string render_agent, render_out, render_mask;
    bool render_deterministic = false;
    render_cmd->add_option("--set", render_set, "evaluation set 0..5")
        ->required()
        ->check(CLI::Range(0, 5));
    render_cmd->add_option("--index", render_index, "map within the set (of the default 100)")
        ->check(CLI::Range(0, 99))
        ->capture_default_str();
    render_cmd->add_option("--seed", render_seed, "evaluation seed")->required()->check(seed_value);
    render_cmd->add_option("--agent", render_agent, "trained agent: draw its trajectory");
    render_cmd->add_option("--mask", render_mask, "mask (default: the agent's own)");
    render_cmd->add_flag("--deterministic", render_deterministic, "most probable actions");
    render_cmd->add_option("--out", render_out, "output SVG file")->required();

    // ---- export ----
    auto* export_cmd = app.add_subcommand("export", "write a checkpoint's policy alone (small "
                                          "file for shipping; no optimiser state)");
    std::string export_in, export_out;
    export_cmd->add_option("--agent", export_in, "trained agent (.mrl)")->required();
    export_cmd->add_option("--out", export_out, "output file")->required();

    // ---- search ----
    auto* search_cmd = app.add_subcommand(
        "search", "find a rubber duck in unknown maps: the agent drives, an occupancy map from "
                  "the sonars gives exploration targets, a camera finds the duck");
    std::string search_agent = default_agent_path(), search_out, search_baseline = "none";
    SearchOptions so;
    search_cmd->add_option("--agent", search_agent, "trained agent (.mrl)")->capture_default_str();
    search_cmd->add_option("--maps", so.maps, "random 25-obstacle maps to search")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    search_cmd->add_option("--seed", so.seed, "seed of the maps and of every search")->required()->check(seed_value);
    search_cmd->add_option("--out", search_out, "output directory")->required();
    search_cmd->add_option("--baseline", search_baseline,
                           "none: frontier targets from the occupancy map; random: uniform "
                           "random targets, no map (the baseline)")
        ->capture_default_str();
    search_cmd->add_option("--pictures", so.pictures, "draw map-<i>.svg for the first this many")
        ->check(CLI::Range(0, 1000))
        ->capture_default_str();
    search_cmd->add_flag("--deterministic", so.deterministic, "take the most probable action");
    search_cmd->add_option("--threads", so.threads, "searches run side by side")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    search_cmd->add_option("--progress", so.progress_seconds,
                           "seconds between progress lines (0: none)")
        ->check(CLI::Range(0.0, 1e6))
        ->capture_default_str();

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }

    try {
        if (*train_cmd) {
            if (resume_dir.empty() == out_dir.empty())
                throw UsageError("train needs exactly one of --out DIR or --resume DIR");
            std::optional<TrainSettings> settings;
            TrainControl control{.resume = !resume_dir.empty(), .stop_after_stages = stop_after};
            if (control.resume) {
                for (const auto* flag : {"--mask", "--preset", "--seed", "--config", "--steps"})
                    if (train_cmd->count(flag) > 0)
                        throw UsageError(std::string(flag) + " cannot be combined with --resume "
                                         "(the run continues with its recorded settings)");
                out_dir = resume_dir;
                settings = settings_of_checkpoint(fs::path(out_dir) / "agent.mrl");
            } else {
                settings = preset_by_name(preset_name);
                if (!settings)
                    throw UsageError("--preset: '" + preset_name + "' is not quick or paper");
                if (!config_path.empty())
                    apply_json(read_json_file(config_path), config_path, *settings);
                // flags given on the command line win over the config file
                if (train_cmd->count("--seed") > 0) settings->seed = seed;
                if (train_cmd->count("--mask") > 0) settings->mask = parse_mask_option(mask_name);
                if (steps > 0) scale_curriculum(*settings, steps);
            }
            // the thread count never changes the result, so it may differ on --resume
            if (train_cmd->count("--matmul-threads") > 0)
                settings->ppo.matmul_threads = matmul_threads;
            const fs::path out(out_dir);
            if (!control.resume && fs::exists(out / "agent.mrl") && !force)
                throw UsageError("--out " + out.string() + " already holds agent.mrl; pass " +
                                 "--force to overwrite it, or --resume to continue it");
            require_writable_dir(out);
            Eigen::setNbThreads(1);  // the trainer's ThreadTeam does the threading
            const auto t0 = std::chrono::steady_clock::now();
            train(*settings, out, progress, control);
            const double secs =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            std::printf("trained %s-mask agent (%s preset, seed %llu) in %s: %s\n",
                        std::string(maskrl::nav::to_string(settings->mask)).c_str(),
                        settings->preset.c_str(),
                        static_cast<unsigned long long>(settings->seed),
                        format_duration(secs).c_str(), (out / "agent.mrl").c_str());
        } else if (*eval_cmd) {
            if (agent_path.empty() && policy_name.empty())
                throw UsageError("eval needs --agent FILE or --policy random");
            if (!policy_name.empty() && policy_name != "random")
                throw UsageError("--policy: '" + policy_name + "' is not random");
            EvalOptions o;
            o.seed = eval_seed;
            o.episodes_per_set = per_set;
            o.denial = parse_denial(deny_ds, no_touch);
            o.deterministic = deterministic;
            o.threads = threads;
            o.progress_seconds = eval_progress;
            std::optional<maskrl::ActorCritic> policy = policy_and_mask(agent_path, eval_mask, o);
            const fs::path out(eval_out);
            require_writable_dir(out);
            Eigen::setNbThreads(1);
            const auto results = evaluate(std::move(policy), o);
            json report = eval_report(results);
            report["config"] = {{"agent", agent_path.empty() ? "random" : agent_path},
                                {"mask", std::string(maskrl::nav::to_string(o.mask))},
                                {"seed", eval_seed},
                                {"episodes_per_set", per_set},
                                {"deny_ds", deny_ds.empty() ? "none" : deny_ds},
                                {"no_touch", no_touch},
                                {"deterministic", deterministic}};
            write_text_file(out / "episodes.csv", episodes_csv(results));
            write_text_file(out / "eval.json", report.dump(2) + "\n");
            std::printf("%s", eval_table(report).c_str());
        } else if (*search_cmd) {
            if (search_baseline == "random")
                so.targets = maskrl::nav::TargetSource::random;
            else if (search_baseline != "none")
                throw UsageError("--baseline: '" + search_baseline + "' is not none or random");
            const LoadedAgent a = load_agent(search_agent);
            if (a.mask != MaskKind::advanced)
                std::fprintf(stderr, "maskrl-nav: note: %s was trained with the %s mask; the "
                             "search drives with the advanced mask\n", search_agent.c_str(),
                             std::string(maskrl::nav::to_string(a.mask)).c_str());
            const fs::path out(search_out);
            require_writable_dir(out);
            Eigen::setNbThreads(1);
            const auto runs = run_searches(a.policy, so);
            json report = search_report(runs);
            report["config"] = {{"agent", search_agent},
                                {"seed", so.seed},
                                {"maps", so.maps},
                                {"baseline", search_baseline},
                                {"deterministic", so.deterministic}};
            const auto tasks = maskrl::nav::search_tasks(so.seed, so.maps);
            for (std::size_t i = 0; i < runs.size(); ++i) {
                if (!runs[i].trace) continue;
                const auto& r = runs[i].result;
                char title[256];
                std::snprintf(title, sizeof title,
                              "map %zu, seed %llu, %s targets: %s after %lld steps, "
                              "%.0f %% explored",
                              i, static_cast<unsigned long long>(so.seed),
                              search_baseline == "random" ? "random" : "frontier",
                              r.success ? "found the duck" : "not found", r.steps,
                              100 * r.explored_fraction);
                write_text_file(out / ("map-" + std::to_string(i) + ".svg"),
                                maskrl::nav::render_search_svg(tasks[i], *runs[i].trace, title));
            }
            write_text_file(out / "search.json", report.dump(2) + "\n");
            std::printf("search (%s targets) over %d maps: success %.1f %%, steps %.0f ± %.0f, "
                        "explored %.1f %%, duck seen in %.1f %%\n",
                        search_baseline == "random" ? "random" : "frontier", so.maps,
                        100 * report["success_rate"].get<double>(),
                        report["steps_mean"].get<double>(), report["steps_std"].get<double>(),
                        100 * report["explored_fraction_mean"].get<double>(),
                        100 * report["seen_rate"].get<double>());
        } else if (*export_cmd) {
            const LoadedAgent a = load_agent(export_in);
            maskrl::CheckpointSections sections;
            maskrl::store_policy(sections, a.policy);
            sections["meta"] = a.meta.dump();
            const fs::path out(export_out);
            if (out.has_parent_path()) require_writable_dir(out.parent_path());
            maskrl::write_checkpoint_file(out, sections);
            std::printf("wrote %s (policy of %s)\n", out.c_str(), export_in.c_str());
        } else if (*render_cmd) {
            EvalOptions o;
            o.seed = render_seed;
            o.episodes_per_set = 100;
            o.deterministic = render_deterministic;
            std::optional<maskrl::ActorCritic> policy =
                policy_and_mask(render_agent, render_mask, o);
            const fs::path out(render_out);
            if (out.has_parent_path()) require_writable_dir(out.parent_path());
            const int index = render_set * o.episodes_per_set + render_index;
            maskrl::nav::NavEnv env;
            maskrl::nav::SvgOptions svg;
            std::vector<maskrl::nav::Vec2> path;
            if (policy) {
                path = run_single_episode(policy, o, index, env);
                const auto& info = env.episode();
                char title[256];
                std::snprintf(title, sizeof title,
                              "set %d map %d, seed %llu: %s after %lld steps, %lld in contact",
                              render_set, render_index,
                              static_cast<unsigned long long>(render_seed),
                              std::string(maskrl::nav::to_string(info.outcome)).c_str(),
                              info.steps, info.collision_steps);
                svg.title = title;
                write_text_file(out, maskrl::nav::render_svg(env, path, svg));
            } else {
                const auto plan = evaluation_plan(o.seed, o.episodes_per_set);
                svg.title = "set " + std::to_string(render_set) + " map " +
                            std::to_string(render_index) + ", seed " + std::to_string(render_seed);
                write_text_file(out, maskrl::nav::render_svg(plan[index].second, {}, svg));
            }
            std::printf("wrote %s\n", out.c_str());
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "maskrl-nav: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
