// maskrl-harvest export: a trained agent (OUT/agent.mrl of `train`) as dependency-free C99: the
// conv trunk, the dense layers and the observation normalisation of the run, with masked
// argmax and sampling (maskrl::export_c).

#include "export.hpp"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include <maskrl/checkpoint.hpp>
#include <maskrl/envs/harvest.hpp>
#include <maskrl/export_c.hpp>
#include <maskrl/file_io.hpp>

#include "../common/out_folder.hpp"
#include "../common/stop_signals.hpp"

namespace harvest_example {

namespace {

namespace fs = std::filesystem;

struct ExportFlags {
    std::string agent, out, weights = "float32", prefix = "harvest_policy";
    bool force = false;
};

/// The map an agent file was trained on (its "harvest" section), checked.
int agent_map(const maskrl::CheckpointSections& sections, const std::string& origin) {
    const auto it = sections.find("harvest");
    if (it == sections.end())
        throw maskrl::CheckpointError(origin + ": no 'harvest' section (the map it was trained "
                                               "on): not an agent written by maskrl-harvest "
                                               "train");
    const std::string& text = it->second;
    const nlohmann::json meta = nlohmann::json::parse(text, nullptr, false);
    if (meta.is_discarded() || !meta.is_object() || !meta.contains("map") ||
        !meta["map"].is_number_integer())
        throw maskrl::CheckpointError(origin + " (harvest): not a JSON object with an integer "
                                               "\"map\"");
    // compared as JSON numbers: get<int>() would cut 4294967300 to 4
    const nlohmann::json& map = meta["map"];
    for (const int size : {4, 10, 16, 24})
        if (map == size) return size;
    throw maskrl::CheckpointError(origin + " (harvest): map " + map.dump() +
                                  ", expected 4, 10, 16 or 24");
}

void run_export(const ExportFlags& f) {
    const std::string origin = f.agent;
    const maskrl::CheckpointSections sections = maskrl::read_checkpoint_file(f.agent);
    const int map = agent_map(sections, origin);
    const maskrl::envs::Harvest env({.map_size = map});
    const maskrl::ActorCritic policy = maskrl::load_policy(sections, origin, env);
    const std::optional<maskrl::ObservationNormalizer> normalizer =
        maskrl::load_observation_normalizer(sections, origin, env.observation_size());
    const maskrl::ExportedC c = maskrl::export_c(
        policy, {.prefix = f.prefix,
                 .weights = f.weights == "int8" ? maskrl::CWeights::int8
                                                : maskrl::CWeights::float32,
                 .observation_normalizer = normalizer ? &*normalizer : nullptr});
    const fs::path dir(f.out);
    if (const std::string problem = example_files::unwritable_dir_problem(dir); !problem.empty())
        throw maskrl::FileError("--out " + dir.string() + ": " + problem);
    const fs::path header = dir / (f.prefix + ".h"), source = dir / (f.prefix + ".c");
    for (const fs::path& p : {header, source}) {
        // a directory or link there is refused with or without --force, so say that first
        if (const std::string problem = example_files::unreplaceable_output_problem(p);
            !problem.empty())
            throw maskrl::FileError("--out: " + problem);
        if (!f.force && fs::exists(fs::symlink_status(p)))
            throw maskrl::FileError("--out: " + p.string() +
                                    " exists (--force replaces it)");
    }
    // a stop by SIGINT or SIGTERM waits until both files are in place
    const example_signals::WritingOutputs writing;
    maskrl::StagedFiles staged;  // both or neither
    staged.add(header, c.header);
    staged.add(source, c.source);
    staged.commit();
    std::printf("wrote %s and %s: %dx%d map, %s weights%s, %lld parameters, %lld bytes of "
                "constants, %lld bytes of static scratch, %lld multiply-adds per decision\n",
                header.c_str(), source.c_str(), map, map, f.weights.c_str(),
                normalizer ? ", observations normalised with the run's statistics" : "",
                c.parameters, c.weight_bytes, c.scratch_bytes, c.macs);
}

}  // namespace

void setup_export(CLI::App& app) {
    auto f = std::make_shared<ExportFlags>();
    CLI::App* cmd = app.add_subcommand(
        "export", "write a trained agent (train's OUT/agent.mrl) as C99: PREFIX.h and PREFIX.c "
                  "with the conv trunk, the dense layers, the run's observation "
                  "normalisation, and masked argmax and sampling (docs/DEPLOY.md)");
    cmd->add_option("--agent", f->agent, "the agent file (train's OUT/agent.mrl)")->required();
    cmd->add_option("--out", f->out, "output folder (created if absent)")->required();
    cmd->add_option("--weights", f->weights,
                    "float32, or int8 (per-channel scales, int32 accumulation)")
        ->check(CLI::IsMember({"float32", "int8"}))
        ->capture_default_str();
    cmd->add_option("--prefix", f->prefix, "the C names' prefix and file stem")
        ->check([](const std::string& p) {
            return maskrl::valid_c_prefix(p) ? std::string()
                                             : "'" + p.substr(0, 60) +
                                                   "' is not a C identifier of 1 to 40 "
                                                   "characters";
        })
        ->capture_default_str();
    cmd->add_flag("--force", f->force, "replace existing output files");
    cmd->callback([f] { run_export(*f); });
}

}  // namespace harvest_example
