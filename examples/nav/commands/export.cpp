// maskrl-nav export: a checkpoint's policy alone, without the training state.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <maskrl/checkpoint.hpp>
#include <memory>
#include <string>

#include "agent.hpp"
#include "commands/commands.hpp"
#include "files.hpp"

namespace nav_example {

namespace {

struct ExportOptions {
    std::string agent, out;
    bool force = false;
};

void run_export(const ExportOptions& o) {
    const LoadedAgent a = load_agent(o.agent);
    maskrl::CheckpointSections sections;
    a.policy.store(sections);
    sections["meta"] = a.meta.dump();
    const fs::path out(o.out);
    require_new_output(out, o.force, "--out", o.agent);
    require_writable_parent(out);
    maskrl::write_checkpoint_file(out, sections);
    std::printf("wrote %s (policy of %s)\n", out.c_str(), o.agent.c_str());
}

}  // namespace

void setup_export(CLI::App& app) {
    auto o = std::make_shared<ExportOptions>();
    auto* cmd = app.add_subcommand("export",
                                   "write a checkpoint's policy alone (small file for "
                                   "shipping; no optimiser state)");
    cmd->add_option("--agent", o->agent, "trained agent (.mrl)")->required();
    cmd->add_option("--out", o->out, "output file")->required();
    cmd->add_flag("--force", o->force, "replace an existing --out file (never the --agent itself)");
    cmd->callback([o] { run_export(*o); });
}

}  // namespace nav_example
