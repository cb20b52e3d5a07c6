#pragma once
// Which robot model maskrl-nav's environments use (`--physics kinematic|ode`, setting
// "physics"), as a name; physics_choice.hpp turns it into a NavConfig::physics.

#include <optional>
#include <string_view>

namespace nav_example {

/// The robot models maskrl-nav can run.
enum class PhysicsModel { kinematic, ode };

/// Its name on the command line, in settings and in reports.
inline std::string_view physics_name(PhysicsModel m) {
    return m == PhysicsModel::ode ? "ode" : "kinematic";
}

/// The model named `name`, or nothing.
inline std::optional<PhysicsModel> parse_physics_name(std::string_view name) {
    if (name == "kinematic") return PhysicsModel::kinematic;
    if (name == "ode") return PhysicsModel::ode;
    return std::nullopt;
}

/// Whether this build has the ODE model.
constexpr bool ode_built() {
#ifdef MASKRL_WITH_ODE
    return true;
#else
    return false;
#endif
}

}  // namespace nav_example
