#pragma once
// A trained agent as maskrl-nav reads it back: the policy and the mask it was trained with.

#include <filesystem>
#include <maskrl/checkpoint.hpp>
#include <maskrl/envs/nav/masks.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/policy.hpp>

#include "files.hpp"
#include "nav_policy.hpp"
#include "physics_model.hpp"
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace nav_example {

/// A checkpoint's policy and metadata.
struct LoadedAgent {
    NavPolicy policy;  ///< with or without memory
    maskrl::envs::nav::MaskKind mask = maskrl::envs::nav::MaskKind::advanced;
    nlohmann::json meta;  ///< the checkpoint's "meta" section
    int decision_steps = 1;  ///< simulator steps per decision it was trained with
    /// Whether it acts with the stall escape outside training (field
    /// "settings.eval_stall_escape", else as it was trained: "settings.stall_escape").
    bool stall_escape = false;
    /// The kinematic model's contact it was trained with (field "settings.contact"; "axes" in
    /// agents from before the setting).
    maskrl::envs::nav::ContactModel contact = maskrl::envs::nav::ContactModel::axes;
    /// The robot model it was trained on (field "settings.physics"; kinematic in agents from
    /// before the setting).
    PhysicsModel physics = PhysicsModel::kinematic;
};

namespace detail {

/// A metadata value for an error message, cut to 80 characters ("missing" for none).
inline std::string shown(const nlohmann::json& field) {
    std::string got = field.is_null() ? "missing" : field.dump();
    return got.size() > 80 ? got.substr(0, 77) + "..." : got;
}

/// Field `key` of the metadata's "settings" object, or null when either is absent (agents
/// written before the setting existed).
inline nlohmann::json setting_of_metadata(const nlohmann::json& meta, const char* key) {
    if (!meta.is_object() || !meta.contains("settings") || !meta["settings"].is_object() ||
        !meta["settings"].contains(key))
        return nullptr;
    return meta["settings"][key];
}

}  // namespace detail

/// The mask a checkpoint's metadata records (field "mask"); `origin` names the file in errors.
inline maskrl::envs::nav::MaskKind mask_of_metadata(const nlohmann::json& meta,
                                                    const std::string& origin) {
    const nlohmann::json field =
        meta.is_object() && meta.contains("mask") ? meta["mask"] : nlohmann::json();
    const auto mask = field.is_string() ? maskrl::envs::nav::parse_mask_kind(field.get<std::string>())
                                        : std::nullopt;
    if (!mask)
        throw maskrl::CheckpointError(origin + " (meta): field 'mask' = " + detail::shown(field) +
                                      ", expected none, simple or advanced");
    return *mask;
}

/// The simulator steps per decision a checkpoint's metadata records (field
/// "settings.decision_steps"; 1 in agents from before the setting).
inline int decision_steps_of_metadata(const nlohmann::json& meta, const std::string& origin) {
    const nlohmann::json field = detail::setting_of_metadata(meta, "decision_steps");
    if (field.is_null()) return 1;
    if (!field.is_number_integer() || field.get<long long>() < 1 || field.get<long long>() > 64)
        throw maskrl::CheckpointError(origin + " (meta): field 'settings.decision_steps' = " +
                                      detail::shown(field) + ", expected an integer in [1, 64]");
    return field.get<int>();
}

/// Whether a checkpoint's metadata records training with the stall escape (field
/// "settings.stall_escape"; false in agents from before the setting).
inline bool stall_escape_of_metadata(const nlohmann::json& meta, const std::string& origin) {
    const nlohmann::json field = detail::setting_of_metadata(meta, "stall_escape");
    if (field.is_null()) return false;
    if (!field.is_boolean())
        throw maskrl::CheckpointError(origin + " (meta): field 'settings.stall_escape' = " +
                                      detail::shown(field) + ", expected true or false");
    return field.get<bool>();
}

/// The stall escape a checkpoint's agent acts with outside training: field
/// "settings.eval_stall_escape" where it is true or false, else as in training.
inline bool acting_stall_escape_of_metadata(const nlohmann::json& meta, const std::string& origin) {
    const nlohmann::json field = detail::setting_of_metadata(meta, "eval_stall_escape");
    if (field.is_null()) return stall_escape_of_metadata(meta, origin);
    if (!field.is_boolean())
        throw maskrl::CheckpointError(origin + " (meta): field 'settings.eval_stall_escape' = " +
                                      detail::shown(field) + ", expected true, false or null");
    return field.get<bool>();
}

/// The contact model a checkpoint's metadata records (field "settings.contact"; axes in agents
/// from before the setting).
inline maskrl::envs::nav::ContactModel contact_of_metadata(const nlohmann::json& meta,
                                                            const std::string& origin) {
    const nlohmann::json field = detail::setting_of_metadata(meta, "contact");
    if (field.is_null()) return maskrl::envs::nav::ContactModel::axes;
    const auto model = field.is_string()
                           ? maskrl::envs::nav::parse_contact_model(field.get<std::string>())
                           : std::nullopt;
    if (!model)
        throw maskrl::CheckpointError(origin + " (meta): field 'settings.contact' = " +
                                      detail::shown(field) + ", expected \"axes\" or \"rigid\"");
    return *model;
}

/// The robot model a checkpoint's metadata records (field "settings.physics"; kinematic in
/// agents from before the setting).
inline PhysicsModel physics_of_metadata(const nlohmann::json& meta, const std::string& origin) {
    const nlohmann::json field = detail::setting_of_metadata(meta, "physics");
    if (field.is_null()) return PhysicsModel::kinematic;
    const auto model = field.is_string() ? parse_physics_name(field.get<std::string>())
                                         : std::nullopt;
    if (!model)
        throw maskrl::CheckpointError(origin + " (meta): field 'settings.physics' = " +
                                      detail::shown(field) +
                                      ", expected \"kinematic\" or \"ode\"");
    return *model;
}

/// The agent in checkpoint sections `sections` read from `origin` (a file name, for errors):
/// its policy, checked against NavEnv's observation size and whole action space, and its
/// metadata. Throws CheckpointError or UsageError naming `origin`.
inline LoadedAgent agent_of_sections(const maskrl::CheckpointSections& sections,
                                     const std::string& origin) {
    using maskrl::envs::nav::NavEnv;
    LoadedAgent a;
    a.policy = load_nav_policy(sections, origin, NavEnv::observation_size,
                               maskrl::ActionSpace::discrete(NavEnv::action_count));
    const auto it = sections.find("meta");
    if (it == sections.end()) throw maskrl::CheckpointError(origin + ": no 'meta' section");
    a.meta = parse_json_limited(it->second, origin + " (meta)");
    a.mask = mask_of_metadata(a.meta, origin);
    a.decision_steps = decision_steps_of_metadata(a.meta, origin);
    a.stall_escape = acting_stall_escape_of_metadata(a.meta, origin);
    a.contact = contact_of_metadata(a.meta, origin);
    a.physics = physics_of_metadata(a.meta, origin);
    return a;
}

/// Reads the agent in `path`; throws CheckpointError naming the file and the problem.
inline LoadedAgent load_agent(const std::filesystem::path& path) {
    const std::string origin = path.string();
    return naming_allocation_failure(
        origin, [&] { return agent_of_sections(read_checkpoint_named(path), origin); });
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
