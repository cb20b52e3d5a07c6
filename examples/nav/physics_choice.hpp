#pragma once
// `--physics kinematic|ode`: which robot model maskrl-nav's environments use. ODE is there only
// where maskrl was built with it (MASKRL_ODE, Debian: libode-dev).

#include <maskrl/envs/nav/physics.hpp>

#include "physics_model.hpp"

#ifdef MASKRL_WITH_ODE
#include <maskrl/envs/nav/ode_robot.hpp>
#endif

namespace nav_example {

/// The NavConfig::physics for `m` (empty: the kinematic model).
inline maskrl::envs::nav::PhysicsFactory physics_factory(PhysicsModel m) {
#ifdef MASKRL_WITH_ODE
    if (m == PhysicsModel::ode) return maskrl::envs::nav::ode_physics();
#endif
    (void)m;
    return {};
}

}  // namespace nav_example
