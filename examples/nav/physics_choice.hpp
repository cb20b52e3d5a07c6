#pragma once
// `--physics kinematic|ode`: which robot model maskrl-nav's environments use. ODE is there only
// where maskrl was built with it (MASKRL_ODE, Debian: libode-dev).

#include <maskrl/envs/nav/physics.hpp>
#include <string>
#include <string_view>

#ifdef MASKRL_WITH_ODE
#include <maskrl/envs/nav/ode_robot.hpp>
#endif

namespace nav_example {

/// The robot models maskrl-nav can run.
enum class PhysicsModel { kinematic, ode };

/// Its name on the command line and in reports.
inline std::string_view physics_name(PhysicsModel m) {
    return m == PhysicsModel::ode ? "ode" : "kinematic";
}

/// Whether this build has the ODE model.
constexpr bool ode_built() {
#ifdef MASKRL_WITH_ODE
    return true;
#else
    return false;
#endif
}

/// The NavConfig::physics for `m` (empty: the kinematic model).
inline maskrl::envs::nav::PhysicsFactory physics_factory(PhysicsModel m) {
#ifdef MASKRL_WITH_ODE
    if (m == PhysicsModel::ode) return maskrl::envs::nav::ode_physics();
#endif
    (void)m;
    return {};
}

}  // namespace nav_example
