// maskrl-nav render: one evaluation map as SVG, with an agent's trajectory on it.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <cstdio>
#include <maskrl/envs/nav/nav_env.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "commands/commands.hpp"
#include "commands/options.hpp"
#include "draw/map_svg.hpp"
#include "evaluate.hpp"
#include "files.hpp"

namespace nav_example {

namespace {

struct RenderOptions {
    int set = 0, index = 0;
    std::uint64_t seed = 0;
    std::string agent, out, mask, contact, physics;
    bool deterministic = false, force = false;
};

void run_render(const RenderOptions& r) {
    require_output_path(r.out, "--out");
    NavEvaluateOptions o;
    o.seed = r.seed;
    o.episodes_per_set = 100;
    o.deterministic = r.deterministic;
    const std::optional<NavPolicy> policy = policy_and_mask(r.agent, r.mask, o);
    o.physics = parse_physics_option(r.physics, o.physics);
    o.contact = parse_contact_option(r.contact, o.contact);
    const fs::path out(r.out);
    require_new_output(out, r.force, "--out", r.agent);
    require_replaceable_output(out, "--out");
    require_writable_parent(out);
    const int index = r.set * o.episodes_per_set + r.index;
    SvgOptions svg;
    if (policy) {
        maskrl::envs::nav::NavEnv env;
        const std::vector<maskrl::envs::nav::Vec2> path = run_single_episode(policy, o, index, env);
        const auto& info = env.episode();
        char title[256];
        std::snprintf(title, sizeof title,
                      "set %d map %d, seed %llu: %s after %lld steps, %lld in contact%s", r.set,
                      r.index, static_cast<unsigned long long>(r.seed),
                      std::string(maskrl::envs::nav::to_string(info.outcome)).c_str(), info.steps,
                      info.collision_steps,
                      o.physics == PhysicsModel::ode ? " (ODE physics)" : "");
        svg.title = title;
        write_text_file(out, render_svg(env, path, svg));
    } else {
        const auto plan = evaluation_plan(o.seed, o.episodes_per_set);
        svg.title = "set " + std::to_string(r.set) + " map " + std::to_string(r.index) + ", seed " +
                    std::to_string(r.seed);
        write_text_file(out, render_svg(plan[static_cast<std::size_t>(index)].second, {}, svg));
    }
    std::printf("wrote %s\n", out.c_str());
}

}  // namespace

void setup_render(CLI::App& app) {
    auto o = std::make_shared<RenderOptions>();
    auto* cmd = app.add_subcommand("render", "draw one evaluation map (and a trajectory)");
    cmd->add_option("--set", o->set, "evaluation set 0..5")->required()->check(CLI::Range(0, 5));
    cmd->add_option("--index", o->index, "map within the set (of the default 100)")
        ->check(CLI::Range(0, 99))
        ->capture_default_str();
    cmd->add_option("--seed", o->seed, "evaluation seed")->required()->check(seed_value);
    cmd->add_option("--agent", o->agent, "trained agent: draw its trajectory");
    cmd->add_option("--mask", o->mask, "mask (default: the agent's own)");
    cmd->add_flag("--deterministic", o->deterministic, "most probable actions");
    add_physics_option(cmd, o->physics);
    add_contact_option(cmd, o->contact);
    cmd->add_option("--out", o->out, "output SVG file")->required();
    cmd->add_flag("--force", o->force, "replace an existing --out file");
    cmd->callback([o] { run_render(*o); });
}

}  // namespace nav_example
