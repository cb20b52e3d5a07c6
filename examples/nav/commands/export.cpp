// maskrl-nav export: a checkpoint's policy alone, without the training state (--format mrl), or
// as dependency-free C99 for the robot's microcontroller (--format c).

#include <CLI/CLI.hpp>
#include <cstdio>
#include <maskrl/checkpoint.hpp>
#include <maskrl/export_c.hpp>
#include <memory>
#include <string>

#include "agent.hpp"
#include "commands/commands.hpp"
#include "export_nav_c.hpp"
#include "files.hpp"

namespace nav_example {

namespace {

struct ExportOptions {
    std::string agent, out, format = "mrl", weights = "float32", prefix = "nav_policy";
    bool force = false;
};

void export_mrl(const ExportOptions& o, const LoadedAgent& a) {
    maskrl::CheckpointSections sections;
    a.policy.store(sections);
    sections["meta"] = a.meta.dump();
    const fs::path out(o.out);
    require_new_output(out, o.force, "--out", o.agent);
    require_replaceable_output(out, "--out");
    require_writable_parent(out);
    write_text_file(out, maskrl::encode_checkpoint(sections));
    std::printf("wrote %s (policy of %s)\n", out.c_str(), o.agent.c_str());
}

void export_c_files(const ExportOptions& o, const LoadedAgent& a) {
    if (o.weights != "float32" && o.weights != "int8")
        throw UsageError("--weights: '" + o.weights + "' is not float32 or int8");
    if (!maskrl::valid_c_prefix(o.prefix) || o.prefix == "nav_robot")
        throw UsageError("--prefix: '" + o.prefix.substr(0, 60) +
                         "' is not a C identifier of 1 to 40 characters (nor nav_robot)");
    const maskrl::ExportCOptions options{
        .prefix = o.prefix,
        .weights = o.weights == "int8" ? maskrl::CWeights::int8 : maskrl::CWeights::float32};
    // a GRU agent's state lives in the C file: <prefix>_reset() at each new goal
    const maskrl::ExportedC policy = a.policy.mlp() ? maskrl::export_c(*a.policy.mlp(), options)
                                                    : maskrl::export_c(*a.policy.gru(), options);
    const NavRobotC robot = nav_robot_c(a.mask, a.decision_steps, a.stall_escape);
    const fs::path dir(o.out);
    require_writable_dir(dir);
    const std::pair<std::string, const std::string*> files[] = {
        {o.prefix + ".h", &policy.header}, {o.prefix + ".c", &policy.source},
        {"nav_robot.h", &robot.header}, {"nav_robot.c", &robot.source}};
    // all four checked before any is written, then written all or none
    for (const auto& [name, text] : files) {
        require_new_output(dir / name, o.force, "--out", o.agent);
        require_replaceable_output(dir / name, "--out");
    }
    StagedFiles staged;
    for (const auto& [name, text] : files) staged.add(dir / name, *text);
    staged.commit();
    std::printf(
        "wrote %s/{%s.h, %s.c, nav_robot.h, nav_robot.c}: %s weights, %lld parameters, "
        "%lld bytes of constants, %lld bytes of static scratch, %lld multiply-adds per "
        "decision; mask %s, a decision every %d step(s), stall escape %s (as the agent acts)\n",
        dir.c_str(), o.prefix.c_str(), o.prefix.c_str(), o.weights.c_str(), policy.parameters,
        policy.weight_bytes, policy.scratch_bytes, policy.macs,
        std::string(maskrl::envs::nav::to_string(a.mask)).c_str(), a.decision_steps,
        a.stall_escape ? "on" : "off");
}

void run_export(const ExportOptions& o) {
    if (o.format != "mrl" && o.format != "c")
        throw UsageError("--format: '" + o.format + "' is not mrl or c");
    require_output_path(o.out, "--out");
    const LoadedAgent a = load_agent(o.agent);
    if (o.format == "mrl")
        export_mrl(o, a);
    else
        export_c_files(o, a);
}

}  // namespace

void setup_export(CLI::App& app) {
    auto o = std::make_shared<ExportOptions>();
    auto* cmd = app.add_subcommand("export",
                                   "write a checkpoint's policy alone (small file for "
                                   "shipping; no optimiser state), or as C99 for a "
                                   "microcontroller (docs/DEPLOY.md)");
    cmd->add_option("--agent", o->agent, "trained agent (.mrl)")->required();
    cmd->add_option("--out", o->out, "output file (mrl) or directory (c)")->required();
    cmd->add_option("--format", o->format,
                    "mrl (a checkpoint) or c (the actor, its forward pass, argmax and sampling "
                    "under a mask, and nav_robot.{h,c}: the advanced mask and the observation's "
                    "frame buffer)")
        ->capture_default_str();
    cmd->add_option("--weights", o->weights,
                    "with --format c: float32, or int8 (per-channel scales, int32 accumulation)")
        ->capture_default_str();
    cmd->add_option("--prefix", o->prefix, "with --format c: the C names' prefix and file stem")
        ->capture_default_str();
    cmd->add_flag("--force", o->force, "replace existing output files (never the --agent itself)");
    cmd->callback([o] { run_export(*o); });
}

}  // namespace nav_example
