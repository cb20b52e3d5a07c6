#pragma once
/// \file
/// A robot physics that `NavEnv` can drive instead of its built-in kinematic model
/// (`move_robot` and `read_touch` in robot.hpp): a rigid-body engine (ode_robot.hpp) plugs in
/// here. The sonars, masks, rewards and maps never see which model moved the robot; they read
/// the pose it reports.
///
/// A virtual base rather than a concept, because the model is picked at run time
/// (`maskrl-nav --physics`) and the engine behind it is an optional dependency that the
/// environment's header must not include.

#include <functional>
#include <memory>

#include "maskrl/envs/nav/geometry.hpp"
#include "maskrl/envs/nav/robot.hpp"

namespace maskrl::envs::nav {

/// A model of the robot's motion and contact against a static world.
class RobotPhysics {
  public:
    virtual ~RobotPhysics() = default;
    /// An independent copy in the same state: stepping both with the same speeds gives the same
    /// poses (so a copied environment carries on exactly as the original would).
    virtual std::unique_ptr<RobotPhysics> clone() const = 0;
    /// Builds the static world from `world` and places the robot at rest at `pose`.
    virtual void reset(const World& world, const Pose& pose) = 0;
    /// One 32 ms control step at target wheel speeds `w`; writes the robot's new pose.
    virtual MoveResult step(Pose& pose, WheelSpeeds w) = 0;
    /// The touch sensors after the last step (both 0 after reset).
    virtual TouchReadings touch() const = 0;
};

/// Makes a fresh physics for an environment (NavConfig::physics); empty means the kinematic
/// model.
using PhysicsFactory = std::function<std::unique_ptr<RobotPhysics>()>;

namespace detail {

/// Owns an environment's physics; copying clones it, so environments stay value types.
class PhysicsSlot {
  public:
    PhysicsSlot() = default;
    PhysicsSlot(const PhysicsSlot& other) : model_(other.model_ ? other.model_->clone() : nullptr) {}
    PhysicsSlot(PhysicsSlot&&) noexcept = default;
    PhysicsSlot& operator=(const PhysicsSlot& other) {
        if (this != &other) model_ = other.model_ ? other.model_->clone() : nullptr;
        return *this;
    }
    PhysicsSlot& operator=(PhysicsSlot&&) noexcept = default;
    ~PhysicsSlot() = default;

    /// The model, or nullptr for the kinematic one.
    RobotPhysics* get() const { return model_.get(); }
    /// Replaces the model (nullptr: back to the kinematic one).
    void set(std::unique_ptr<RobotPhysics> model) { model_ = std::move(model); }

  private:
    std::unique_ptr<RobotPhysics> model_;
};

}  // namespace detail

}  // namespace maskrl::envs::nav
