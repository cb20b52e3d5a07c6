// maskrl-nav search: find a rubber duck in unknown maps (the paper's section 3.4).

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "agent.hpp"
#include "commands/commands.hpp"
#include "commands/options.hpp"
#include "draw/search_svg.hpp"
#include "files.hpp"
#include "search/run_searches.hpp"

namespace nav_example {

namespace {

struct SearchCommandOptions {
    std::string agent = default_agent_path(), out, baseline = "none", stall_escape, contact,
        physics;
    SearchOptions search;
    bool force = false;
};

/// The index i of a picture name map-<i>.svg: `digits` is i written the way the search writes
/// it (decimal, no leading zero), at most 9 digits.
bool parse_picture_index(const std::string& digits, std::size_t& index) {
    if (digits.empty() || digits.size() > 9 ||
        !std::all_of(digits.begin(), digits.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
        return false;
    index = std::stoul(digits);
    return std::to_string(index) == digits;
}

void run_search_command(SearchCommandOptions c) {
    SearchOptions& so = c.search;
    if (c.baseline == "random")
        so.targets = TargetSource::random;
    else if (c.baseline != "none")
        throw UsageError("--baseline: '" + c.baseline + "' is not none or random");
    require_output_path(c.out, "--out");
    const LoadedAgent a = load_agent(c.agent);
    if (a.mask != maskrl::envs::nav::MaskKind::advanced)
        std::fprintf(stderr,
                     "maskrl-nav: note: %s was trained with the %s mask; the search drives with "
                     "the advanced mask\n",
                     c.agent.c_str(), std::string(maskrl::envs::nav::to_string(a.mask)).c_str());
    // decide as the agent was trained; the camera and the map then update once per decision
    so.decision_steps = a.decision_steps;
    so.stall_escape = parse_stall_escape_option(c.stall_escape, a.stall_escape);
    so.contact = parse_contact_option(c.contact, a.contact);
    so.physics = parse_physics_option(c.physics, a.physics);
    const fs::path out(c.out);
    require_writable_dir(out);
    const FolderLock lock(out, "maskrl-nav search, started " + utc_now());
    // everything the end writes, refused now rather than after the searches
    std::vector<std::string> outputs{"search.json"};
    for (int i = 0; i < std::min(so.pictures, so.maps); ++i)
        outputs.push_back("map-" + std::to_string(i) + ".svg");
    require_replaceable_outputs(out, outputs, "--out");
    json config = {{"agent", c.agent},
                   {"seed", so.seed},
                   {"maps", so.maps},
                   {"baseline", c.baseline},
                   {"deterministic", so.deterministic},
                   {"decision_steps", so.decision_steps},
                   {"stall_escape", so.stall_escape}};
    // Named only when it is not the first model, so such a report stays as it was.
    if (so.physics != PhysicsModel::kinematic)
        config["physics"] = std::string(physics_name(so.physics));
    else if (so.contact != maskrl::envs::nav::ContactModel::axes)
        config["contact"] = std::string(maskrl::envs::nav::contact_model_name(so.contact));
    require_same_report(out, "search.json", config, c.force, "--out");  // another search's
    const auto runs = run_searches(a.policy, so);
    json report = search_report(runs);
    report["config"] = std::move(config);
    const char* targets = c.baseline == "random" ? "random" : "frontier";
    const auto tasks = search_tasks(so.seed, so.maps);
    StagedFiles files;  // the pictures and search.json, all or none
    for (std::size_t i = 0; i < runs.size(); ++i) {
        if (!runs[i].trace) continue;
        const auto& r = runs[i].result;
        char title[256];
        std::snprintf(title, sizeof title,
                      "map %zu, seed %llu, %s targets: %s after %lld steps, %.0f %% explored", i,
                      static_cast<unsigned long long>(so.seed), targets,
                      r.success ? "found the duck" : "not found", r.steps,
                      100 * r.explored_fraction);
        files.add(out / ("map-" + std::to_string(i) + ".svg"),
                  render_search_svg(tasks[i], *runs[i].trace, title));
    }
    files.add(out / "search.json", json_file_text(report));
    files.commit();
    // the pictures of an earlier search past this one's count would pass for this one's
    std::size_t drawn = 0;
    for (const auto& run : runs) drawn += run.trace ? 1 : 0;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(out, ec)) {
        const std::string name = entry.path().filename().string();
        std::size_t index = 0;
        if (name.size() > 8 && name.starts_with("map-") && name.ends_with(".svg") &&
            parse_picture_index(name.substr(4, name.size() - 8), index) && index >= drawn &&
            entry.is_regular_file(ec) && !entry.is_symlink(ec))
            fs::remove(entry.path(), ec);
    }
    std::printf(
        "search (%s targets) over %d maps: success %.1f %%, steps %.0f ± %.0f, "
        "explored %.1f %%, duck seen in %.1f %%\n",
        targets, so.maps, 100 * report["success_rate"].get<double>(),
        report["steps_mean"].get<double>(), report["steps_std"].get<double>(),
        100 * report["explored_fraction_mean"].get<double>(),
        100 * report["seen_rate"].get<double>());
}

}  // namespace

void setup_search(CLI::App& app) {
    auto o = std::make_shared<SearchCommandOptions>();
    SearchOptions& so = o->search;
    auto* cmd = app.add_subcommand(
        "search",
        "find a rubber duck in unknown maps: the agent drives, an occupancy map from "
        "the sonars gives exploration targets, a camera finds the duck");
    cmd->add_option("--agent", o->agent, "trained agent (.mrl)")->capture_default_str();
    cmd->add_option("--maps", so.maps, "random 25-obstacle maps to search")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    cmd->add_option("--seed", so.seed, "seed of the maps and of every search")
        ->required()
        ->check(seed_value);
    cmd->add_option("--out", o->out, "output directory")->required();
    cmd->add_flag("--force", o->force,
                  "replace the search.json and pictures of another search in --out (of another "
                  "agent, seed or setting; the same search is always replaced)");
    cmd->add_option("--baseline", o->baseline,
                    "none: frontier targets from the occupancy map; random: uniform random "
                    "targets, no map (the baseline)")
        ->capture_default_str();
    cmd->add_option("--pictures", so.pictures, "draw map-<i>.svg for the first this many")
        ->check(CLI::Range(0, 1000))
        ->capture_default_str();
    cmd->add_option("--stall-escape", o->stall_escape,
                    "on or off: the stall escape on top of the mask (default: as the agent acts, "
                    "its setting eval_stall_escape, else as it was trained)");
    add_physics_option(cmd, o->physics);
    add_contact_option(cmd, o->contact);
    cmd->add_flag("--deterministic", so.deterministic, "take the most probable action");
    cmd->add_option("--threads", so.threads, "searches run side by side")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    cmd->add_option("--progress", so.progress_seconds, "seconds between progress lines (0: none)")
        ->check(progress_seconds_value)
        ->capture_default_str();
    cmd->callback([o] { run_search_command(*o); });
}

}  // namespace nav_example
