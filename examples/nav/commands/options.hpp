#pragma once
// Option parsing shared by maskrl-nav's subcommands: seeds, masks, and an agent with its mask.

#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <maskrl/envs/nav/masks.hpp>
#include <maskrl/policy.hpp>
#include <optional>
#include <string>

#include "../../common/cli_values.hpp"
#include "agent.hpp"
#include "evaluate.hpp"
#include "files.hpp"
#include "physics_choice.hpp"

namespace nav_example {

// seeds and progress periods: the checks shared with the other example programs
using example_cli::progress_seconds_value;
using example_cli::seed_value;

/// The mask named by `--mask`.
inline maskrl::envs::nav::MaskKind parse_mask_option(const std::string& name) {
    const auto m = maskrl::envs::nav::parse_mask_kind(name);
    if (!m) throw UsageError("--mask: '" + name + "' is not none, simple or advanced");
    return *m;
}

/// `--stall-escape on|off` (empty: `fallback`, the agent's own setting).
inline bool parse_stall_escape_option(const std::string& value, bool fallback) {
    if (value.empty()) return fallback;
    if (value == "on") return true;
    if (value == "off") return false;
    throw UsageError("--stall-escape: '" + value + "' is not on or off");
}

/// `--physics kinematic|ode` (empty: `fallback`, the agent's own); ODE only where this build
/// has it.
inline PhysicsModel parse_physics_option(const std::string& name,
                                         PhysicsModel fallback = PhysicsModel::kinematic) {
    const std::optional<PhysicsModel> m = name.empty() ? fallback : parse_physics_name(name);
    if (!m) throw UsageError("--physics: '" + name + "' is not kinematic or ode");
    if (*m == PhysicsModel::kinematic) return *m;
    if (!ode_built())
        throw UsageError("--physics ode: this maskrl-nav was built without ODE (install "
                         "libode-dev and configure again with MASKRL_ODE on)");
    return PhysicsModel::ode;
}

/// `--contact axes|rigid` (empty: `fallback`, the agent's own).
inline maskrl::envs::nav::ContactModel parse_contact_option(
    const std::string& name, maskrl::envs::nav::ContactModel fallback) {
    if (name.empty()) return fallback;
    const auto model = maskrl::envs::nav::parse_contact_model(name);
    if (!model) throw UsageError("--contact: '" + name + "' is not axes or rigid");
    return *model;
}

/// Adds `--contact` to `cmd`, stored in `name`.
inline void add_contact_option(CLI::App* cmd, std::string& name) {
    cmd->add_option("--contact", name,
                    "the kinematic model's contact: axes (the first model: slides along the "
                    "arena's axes) or rigid (along each contact's normal and tangent); default: "
                    "as the agent was trained, axes without an agent");
}

/// Adds `--physics` to `cmd`, stored in `name`.
inline void add_physics_option(CLI::App* cmd, std::string& name) {
    cmd->add_option("--physics", name,
                    "robot model: kinematic (ours) or ode (rigid bodies in the Open Dynamics "
                    "Engine, as in the authors' Webots world); default: as the agent was "
                    "trained, kinematic without an agent");
}

/// The agent's policy (none for an empty path) and the mask to evaluate with: `mask_option`
/// if given, else the agent's own, else the advanced mask.
inline std::optional<NavPolicy> policy_and_mask(const std::string& agent_path,
                                                const std::string& mask_option,
                                                NavEvaluateOptions& o) {
    std::optional<NavPolicy> policy;
    if (!agent_path.empty()) {
        LoadedAgent a = load_agent(agent_path);
        policy = std::move(a.policy);
        o.mask = a.mask;
        o.decision_steps = a.decision_steps;
        o.stall_escape = a.stall_escape;
        o.contact = a.contact;
        o.physics = a.physics;
    }
    if (!mask_option.empty()) o.mask = parse_mask_option(mask_option);
    return policy;
}

}  // namespace nav_example
