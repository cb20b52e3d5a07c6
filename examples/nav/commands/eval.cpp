// maskrl-nav eval: the paper's 600-map evaluation of an agent, or of the random policy.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <sstream>
#include <string>

#include "commands/commands.hpp"
#include "commands/options.hpp"
#include "evaluate.hpp"
#include "files.hpp"

namespace nav_example {

namespace {

struct EvalCommandOptions {
    std::string agent, policy, mask, deny_ds, out, stall_escape, contact, physics;
    std::uint64_t seed = 0;
    int per_set = 100, threads = 2;
    bool no_touch = false, deterministic = false, force = false;
    double progress = 5;
};

/// The sensors `--deny-ds` and `--no-touch` take away.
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
        if (used != item.size() || item.empty() || i < 0 || i >= maskrl::envs::nav::sonar_count)
            throw UsageError("--deny-ds: '" + item + "' is not a sensor index in 0..12 (or use " +
                             "all / half)");
        d.sonars.push_back(i);
    }
    return d;
}

void run_eval(const EvalCommandOptions& c) {
    if (c.agent.empty() && c.policy.empty())
        throw UsageError("eval needs --agent FILE or --policy random");
    if (!c.policy.empty() && c.policy != "random")
        throw UsageError("--policy: '" + c.policy + "' is not random");
    require_output_path(c.out, "--out");
    NavEvaluateOptions o;
    o.seed = c.seed;
    o.episodes_per_set = c.per_set;
    o.denial = parse_denial(c.deny_ds, c.no_touch);
    o.deterministic = c.deterministic;
    o.threads = c.threads;
    o.progress_seconds = c.progress;
    const std::optional<NavPolicy> policy = policy_and_mask(c.agent, c.mask, o);
    o.physics = parse_physics_option(c.physics, o.physics);
    o.stall_escape = parse_stall_escape_option(c.stall_escape, o.stall_escape);
    o.contact = parse_contact_option(c.contact, o.contact);
    const fs::path out(c.out);
    require_writable_dir(out);
    const FolderLock lock(out, "maskrl-nav eval, started " + utc_now());
    json config = {{"agent", c.agent.empty() ? "random" : c.agent},
                   {"policy", policy ? policy->kind() : "random"},
                   {"mask", std::string(maskrl::envs::nav::to_string(o.mask))},
                   {"seed", c.seed},
                   {"episodes_per_set", c.per_set},
                   {"deny_ds", c.deny_ds.empty() ? "none" : c.deny_ds},
                   {"no_touch", c.no_touch},
                   {"deterministic", c.deterministic},
                   {"decision_steps", o.decision_steps},
                   {"stall_escape", o.stall_escape}};
    // Named only when it is not the default, so a kinematic report stays as it was.
    if (o.physics != PhysicsModel::kinematic)
        config["physics"] = std::string(physics_name(o.physics));
    else if (o.contact != maskrl::envs::nav::ContactModel::axes)
        config["contact"] = std::string(maskrl::envs::nav::contact_model_name(o.contact));
    // what the end would refuse, refused before the evaluation: special files, and the
    // results of another evaluation without --force
    require_replaceable_outputs(out, {"episodes.csv", "eval.json"}, "--out");
    require_same_report(out, "eval.json", config, c.force, "--out");
    const NavEvaluationResult results = evaluate(policy, o);
    json report = eval_report(results);
    report["config"] = std::move(config);
    StagedFiles files;  // both or neither
    files.add(out / "episodes.csv", episodes_csv(results));
    files.add(out / "eval.json", json_file_text(report));
    files.commit();
    std::printf("%s", eval_table(report).c_str());
}

}  // namespace

void setup_eval(CLI::App& app) {
    auto o = std::make_shared<EvalCommandOptions>();
    auto* cmd = app.add_subcommand("eval", "evaluate on the 600-map protocol");
    auto* agent = cmd->add_option("--agent", o->agent, "trained agent (.mrl)");
    auto* policy = cmd->add_option("--policy", o->policy,
                                   "random: uniform over allowed actions (the paper's mask-only "
                                   "ablation)");
    agent->excludes(policy);
    cmd->add_option("--mask", o->mask, "mask (default: the agent's own; random: advanced)");
    cmd->add_option("--seed", o->seed, "evaluation seed (fixes the 600 maps)")
        ->required()
        ->check(seed_value);
    cmd->add_option("--episodes-per-set", o->per_set, "episodes per set (6 sets)")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    cmd->add_option("--deny-ds", o->deny_ds, "deny distance sensors: all, half or I,J,...");
    cmd->add_flag("--no-touch", o->no_touch, "deny the touch sensors");
    cmd->add_option("--stall-escape", o->stall_escape,
                    "on or off: the stall escape on top of the mask (ours, not the paper's; "
                    "default: as the agent acts, its setting eval_stall_escape, else as it was "
                    "trained)");
    cmd->add_flag("--deterministic", o->deterministic, "take the most probable action");
    add_physics_option(cmd, o->physics);
    add_contact_option(cmd, o->contact);
    cmd->add_option("--threads", o->threads, "threads stepping environments")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    cmd->add_option("--out", o->out, "output directory")->required();
    cmd->add_flag("--force", o->force,
                  "replace the eval.json and episodes.csv of another evaluation in --out (of "
                  "another agent, seed or setting; the same evaluation is always replaced)");
    cmd->add_option("--progress", o->progress, "seconds between progress lines (0: none)")
        ->check(progress_seconds_value)
        ->capture_default_str();
    cmd->callback([o] { run_eval(*o); });
}

}  // namespace nav_example
