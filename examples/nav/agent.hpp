#pragma once
// A trained agent as maskrl-nav reads it back: the policy and the mask it was trained with.

#include <filesystem>
#include <maskrl/checkpoint.hpp>
#include <maskrl/envs/nav/masks.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/policy.hpp>

#include "files.hpp"
#include <nlohmann/json.hpp>
#include <string>

namespace nav_example {

/// A checkpoint's policy and metadata.
struct LoadedAgent {
    maskrl::ActorCritic policy;
    maskrl::envs::nav::MaskKind mask = maskrl::envs::nav::MaskKind::advanced;
    nlohmann::json meta;  ///< the checkpoint's "meta" section
};

/// Reads the agent in `path`; throws CheckpointError naming the file and the problem.
inline LoadedAgent load_agent(const std::filesystem::path& path) {
    using maskrl::envs::nav::NavEnv;
    const auto sections = maskrl::read_checkpoint_file(path);
    LoadedAgent a;
    a.policy = maskrl::load_policy(sections, path.string(), NavEnv::observation_size,
                                   NavEnv::action_count);
    const auto it = sections.find("meta");
    if (it == sections.end()) throw maskrl::CheckpointError(path.string() + ": no 'meta' section");
    try {
        a.meta = parse_json_limited(it->second, path.string() + " (meta)");
        const auto mask = maskrl::envs::nav::parse_mask_kind(a.meta.at("mask").get<std::string>());
        if (!mask) throw std::runtime_error("unknown mask");
        a.mask = *mask;
    } catch (const std::exception& e) {
        throw maskrl::CheckpointError(path.string() + ": bad metadata (" + e.what() + ")");
    }
    return a;
}

/// The shipped agent: models/nav-advanced.mrl from the working directory, else from the source
/// tree this program was built from.
inline std::string default_agent_path() {
    const std::filesystem::path local = "models/nav-advanced.mrl";
#ifdef MASKRL_SOURCE_DIR
    const std::filesystem::path source = std::filesystem::path(MASKRL_SOURCE_DIR) / local;
    if (!std::filesystem::exists(local) && std::filesystem::exists(source)) return source.string();
#endif
    return local.string();
}

}  // namespace nav_example
