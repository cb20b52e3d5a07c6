#pragma once
/// \file
/// The authors' Webots robot as rigid bodies in the Open Dynamics Engine (ODE, the engine
/// inside Webots; Debian: libode-dev), a `RobotPhysics` for `NavEnv`: link maskrl::ode and set
/// `NavConfig::physics = ode_physics()`. The bodies are those of the authors' world
/// (`find_avoid_v2_world.wbt`): a 0.10 x 0.10 x 0.05 m box body, two wheel cylinders on hinges
/// with velocity motors, two castor spheres and the two bumper capsules, in Webots' default
/// world settings. docs/nav-env.md ("ODE model") gives every number and choice.

#include <ode/ode.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <memory>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "maskrl/envs/nav/geometry.hpp"
#include "maskrl/envs/nav/physics.hpp"
#include "maskrl/envs/nav/robot.hpp"

namespace maskrl::envs::nav {

/// Settings of the ODE model (Webots' defaults where Webots has one).
struct OdeSettings {
    /// ODE steps per 32 ms control step (docs/nav-env.md says how 8 was chosen).
    int substeps = 8;
    /// Error reduction parameter of joints and contacts (Webots' WorldInfo default).
    double erp = 0.2;
    /// Constraint force mixing of joints and contacts (Webots' WorldInfo default).
    double cfm = 1e-5;
    /// Coulomb friction of every contact but the castors' (Webots' default contact).
    double friction = 1.0;
    /// Friction of a castor sphere on the floor: 0, a ball that rolls freely (a choice; the
    /// authors' world does not say how its castors turn).
    double castor_friction = 0.0;
    /// Largest torque of each wheel's velocity motor (N m, the authors' maxTorque).
    double max_motor_torque = 10.0;
    /// Density of the body box and the wheels (kg/m^3, Webots' default).
    double density = 1000.0;
    /// Gravity (m/s^2, Webots' default).
    double gravity = 9.81;
};

/// Body and sensor dimensions of the ODE robot (the authors' world), in the robot frame:
/// x forward, y left, z up, origin at the wheel axle.
namespace ode_robot_geometry {
/// Body box size (m).
inline constexpr double body_x = 0.10, body_y = 0.10, body_z = 0.05;
/// Wheel width (m); the radius is `wheel_radius` and the hinge anchors are at y = +-0.06.
inline constexpr double wheel_width = 0.02;
/// Castor spheres: radius, x positions +-castor_x, height castor_z below the axle (m).
inline constexpr double castor_radius = 0.01, castor_x = 0.04, castor_z = -0.03;
/// Bumper capsules along y: radius `bumper_radius`, cylinder length, centre (m).
inline constexpr double bumper_length = 0.05, bumper_y = 0.031, bumper_z = -0.010;
/// Height of every static obstacle and wall (m): above the robot and its sensors.
inline constexpr double obstacle_height = 0.2;
/// Thickness of a wall (m); its inner face lies on the wall's line, away from the arena centre.
inline constexpr double wall_thickness = 0.01;
}  // namespace ode_robot_geometry

namespace detail {

/// ODE's messages ("LCP internal error", ...) counted instead of printed.
inline std::atomic<long long>& ode_message_counter() {
    static std::atomic<long long> count{0};
    return count;
}

inline void count_ode_message(int, const char*, va_list) { ++ode_message_counter(); }

/// ODE initialised once per process, and its per-thread data for the calling thread.
inline void ode_ready_for_this_thread() {
    static std::once_flag once;
    std::call_once(once, [] {
        if (!dInitODE2(0)) throw std::runtime_error("ODE: dInitODE2 failed");
        dSetMessageHandler(&count_ode_message);
    });
    thread_local bool allocated = false;
    if (!allocated) {
        if (!dAllocateODEDataForThread(dAllocateMaskAll))
            throw std::runtime_error("ODE: dAllocateODEDataForThread failed");
        allocated = true;
    }
}

}  // namespace detail

/// Messages ODE has reported in this process (each one a step its solver could not solve
/// exactly, e.g. "LCP internal error"); ODE's default handler would print them.
inline long long ode_message_count() { return detail::ode_message_counter().load(); }

/// The robot in ODE: one world per robot, rebuilt at each reset, so an episode never depends
/// on the ones before it. Steps with dWorldStep (the exact solver; the iterative
/// dWorldQuickStep covers a fraction of the commanded distance on this small robot).
class OdeRobot final : public RobotPhysics {
  public:
    /// A robot with the given settings; reset() builds its world.
    explicit OdeRobot(OdeSettings settings = {}) : settings_(settings) {
        if (settings_.substeps < 1 || settings_.substeps > 1000)
            throw std::invalid_argument("OdeSettings.substeps = " +
                                        std::to_string(settings_.substeps) +
                                        ", expected 1 to 1000");
        detail::ode_ready_for_this_thread();
    }
    OdeRobot(const OdeRobot&) = delete;
    OdeRobot& operator=(const OdeRobot&) = delete;
    ~OdeRobot() override { destroy(); }

    /// The copy is built as this robot was at reset and replays the wheel speeds of every step
    /// since (ODE's state cannot be set bit for bit: setting a body's quaternion normalises it
    /// again), so it costs as much as the steps so far.
    std::unique_ptr<RobotPhysics> clone() const override {
        auto copy = std::make_unique<OdeRobot>(settings_);
        if (!world_) return copy;
        copy->build(shapes_, reset_pose_);
        Pose pose = reset_pose_;
        for (const auto& [w, count] : speed_runs_)
            for (long long i = 0; i < count; ++i) copy->step(pose, w);
        return copy;
    }

    void reset(const World& world, const Pose& pose) override {
        build(world.shapes(), pose);
        touch_ = {};
    }

    MoveResult step(Pose& pose, WheelSpeeds w) override {
        if (!world_) throw std::logic_error("OdeRobot::step before reset");
        detail::ode_ready_for_this_thread();
        const Pose start = pose_;
        const double dt = step_seconds / settings_.substeps;
        if (!speed_runs_.empty() && speed_runs_.back().first == w)
            ++speed_runs_.back().second;
        else
            speed_runs_.emplace_back(w, 1);
        dJointSetHingeParam(hinges_[0], dParamVel, w.left);
        dJointSetHingeParam(hinges_[1], dParamVel, w.right);
        blocked_ = false;
        for (int k = 0; k < settings_.substeps; ++k) {
            touch_ = {};
            pending_.clear();
            dSpaceCollide2(reinterpret_cast<dGeomID>(robot_space_),
                           reinterpret_cast<dGeomID>(static_space_), this, &OdeRobot::near);
            add_contacts();
            dWorldStep(world_, dt);
            dJointGroupEmpty(contacts_);
        }
        pose_ = read_pose(pose_.yaw);
        pose = pose_;
        // What share of the kinematic model's motion (robot-point travel) the step achieved.
        const Pose free_end = integrate(start, w, step_seconds);
        const double wanted = length(free_end.position - start.position) +
                              robot_reach * std::abs(free_end.yaw - start.yaw);
        const double done = length(pose_.position - start.position) +
                            robot_reach * std::abs(pose_.yaw - start.yaw);
        MoveResult r;
        r.blocked = blocked_;
        r.fraction = wanted > 0.0 ? std::clamp(done / wanted, 0.0, 1.0) : 1.0;
        return r;
    }

    /// Which bumper capsule touched a static shape in the step's last sub-step.
    TouchReadings touch() const override { return touch_; }

    /// The settings.
    const OdeSettings& settings() const { return settings_; }

    /// The body's height above the floor and its tilt (rad) from upright, for checks.
    std::array<double, 2> height_and_tilt() const {
        const dReal* p = dBodyGetPosition(bodies_[0]);
        const dReal* r = dBodyGetRotation(bodies_[0]);
        return {p[2], std::acos(std::clamp(static_cast<double>(r[10]), -1.0, 1.0))};
    }

  private:
    enum Part : int { body_part, wheel_part, castor_part, left_bumper, right_bumper, still };

    void destroy() {
        if (!world_) return;
        dJointGroupDestroy(contacts_);
        dSpaceDestroy(static_space_);
        dSpaceDestroy(robot_space_);
        dWorldDestroy(world_);
        dThreadingFreeImplementation(threading_);
        world_ = nullptr;
    }

    void build(const std::vector<Shape>& shapes, const Pose& pose) {
        namespace g = ode_robot_geometry;
        detail::ode_ready_for_this_thread();
        destroy();
        shapes_ = shapes;
        pose_ = reset_pose_ = pose;
        next_serial_ = 0;
        pending_.reserve(16);
        speed_runs_.clear();
        world_ = dWorldCreate();
        dWorldSetGravity(world_, 0, 0, -settings_.gravity);
        dWorldSetERP(world_, settings_.erp);
        dWorldSetCFM(world_, settings_.cfm);
        // A stepping "threading implementation" of its own: without one, every world shares
        // ODE's default, which is not safe when robots step on several threads at once.
        threading_ = dThreadingAllocateSelfThreadedImplementation();
        dWorldSetStepThreadingImplementation(
            world_, dThreadingImplementationGetFunctions(threading_), threading_);
        robot_space_ = dSimpleSpaceCreate(nullptr);
        static_space_ = dSimpleSpaceCreate(nullptr);
        contacts_ = dJointGroupCreate(0);
        // Simple spaces keep insertion order, so contacts come in the same order every run.
        dSpaceSetCleanup(robot_space_, 1);
        dSpaceSetCleanup(static_space_, 1);

        tag(dCreatePlane(static_space_, 0, 0, 1, 0), still);
        for (const Shape& s : shapes) add_static(s);

        const double c = std::cos(pose.yaw), sn = std::sin(pose.yaw);
        dMatrix3 yaw_r;
        dRFromAxisAndAngle(yaw_r, 0, 0, 1, pose.yaw);
        const double axle_z = wheel_radius;
        auto at = [&](double x, double y) {
            return std::array<double, 2>{pose.position.x + c * x - sn * y,
                                         pose.position.y + sn * x + c * y};
        };
        // Body: the box, the castors and the bumper capsules on one rigid body; the box alone
        // carries mass (the castors' 4 g each are left out, the capsules are sensors).
        const dBodyID body = dBodyCreate(world_);
        dMass m;
        dMassSetBox(&m, settings_.density, g::body_x, g::body_y, g::body_z);
        dBodySetMass(body, &m);
        dBodySetPosition(body, pose.position.x, pose.position.y, axle_z);
        dBodySetRotation(body, yaw_r);
        attach(dCreateBox(robot_space_, g::body_x, g::body_y, g::body_z), body, 0, 0, 0, false,
               body_part);
        for (double x : {g::castor_x, -g::castor_x})
            attach(dCreateSphere(robot_space_, g::castor_radius), body, x, 0, g::castor_z, false,
                   castor_part);
        attach(dCreateCapsule(robot_space_, bumper_radius, g::bumper_length), body, bumper_x,
               g::bumper_y, g::bumper_z, true, left_bumper);
        attach(dCreateCapsule(robot_space_, bumper_radius, g::bumper_length), body, bumper_x,
               -g::bumper_y, g::bumper_z, true, right_bumper);
        bodies_[0] = body;
        // Wheels: cylinders along y on hinges at the axle, driven by velocity motors. A wheel
        // turning forward about +y rolls the robot forward.
        const double half_track = 0.5 * wheel_separation;
        for (int side = 0; side < 2; ++side) {
            const double y = side == 0 ? half_track : -half_track;
            const dBodyID wheel = dBodyCreate(world_);
            dMassSetCylinder(&m, settings_.density, 2, wheel_radius, g::wheel_width);
            dBodySetMass(wheel, &m);
            const auto p = at(0, y);
            dBodySetPosition(wheel, p[0], p[1], axle_z);
            dBodySetRotation(wheel, yaw_r);
            attach(dCreateCylinder(robot_space_, wheel_radius, g::wheel_width), wheel, 0, 0, 0,
                   true, wheel_part);
            const dJointID hinge = dJointCreateHinge(world_, nullptr);
            dJointAttach(hinge, body, wheel);
            dJointSetHingeAnchor(hinge, p[0], p[1], axle_z);
            dJointSetHingeAxis(hinge, sn, -c, 0);
            dJointSetHingeParam(hinge, dParamFMax, settings_.max_motor_torque);
            dJointSetHingeParam(hinge, dParamVel, 0);
            hinges_[static_cast<std::size_t>(side)] = hinge;
            bodies_[static_cast<std::size_t>(side + 1)] = wheel;
        }
    }

    // Each geom's data: its creation serial (a stable order for the contacts) and its part.
    void tag(dGeomID geom, Part part) {
        dGeomSetData(geom, reinterpret_cast<void*>((next_serial_++ << 3) | part));
    }
    static std::intptr_t key_of(dGeomID geom) {
        return reinterpret_cast<std::intptr_t>(dGeomGetData(geom));
    }
    static Part part_of(dGeomID geom) { return static_cast<Part>(key_of(geom) & 7); }

    // Puts `geom` on `body` at (x, y, z) in the body frame; `along_y` turns a capsule or
    // cylinder (ODE's axis: z) to lie along y.
    void attach(dGeomID geom, dBodyID body, double x, double y, double z, bool along_y,
                       Part part) {
        dGeomSetBody(geom, body);
        dGeomSetOffsetPosition(geom, x, y, z);
        if (along_y) {
            dMatrix3 r;
            dRFromAxisAndAngle(r, 1, 0, 0, 0.5 * std::numbers::pi);
            dGeomSetOffsetRotation(geom, r);
        }
        tag(geom, part);
    }

    void add_static(const Shape& s) {
        namespace g = ode_robot_geometry;
        const double h = g::obstacle_height;
        dGeomID geom = nullptr;
        switch (s.kind) {
            case ShapeKind::rectangle: {
                geom = dCreateBox(static_space_, 2 * s.half.x, 2 * s.half.y, h);
                dGeomSetPosition(geom, s.center.x, s.center.y, 0.5 * h);
                dMatrix3 r;
                dRFromAxisAndAngle(r, 0, 0, 1, std::atan2(s.axis.y, s.axis.x));
                dGeomSetRotation(geom, r);
                break;
            }
            case ShapeKind::circle:
                geom = dCreateCylinder(static_space_, s.radius, h);
                dGeomSetPosition(geom, s.center.x, s.center.y, 0.5 * h);
                break;
            case ShapeKind::segment: {
                // Our walls have no thickness; ODE's box gets one, all of it on the side away
                // from the arena centre (where the robot never is).
                Vec2 n = perp(s.axis);
                if (dot(n, s.center) < 0.0) n = -1.0 * n;
                const Vec2 c = s.center + (0.5 * g::wall_thickness) * n;
                geom = dCreateBox(static_space_, 2 * s.half.x, g::wall_thickness, h);
                dGeomSetPosition(geom, c.x, c.y, 0.5 * h);
                dMatrix3 r;
                dRFromAxisAndAngle(r, 0, 0, 1, std::atan2(s.axis.y, s.axis.x));
                dGeomSetRotation(geom, r);
                break;
            }
        }
        tag(geom, still);
    }

    // The contacts of one robot geom with one static geom, as dCollide found them.
    struct PairContacts {
        static constexpr int max_contacts = 8;
        std::intptr_t robot_key = 0, static_key = 0;
        dGeomID robot = nullptr, other = nullptr;
        int count = 0;
        std::array<dContactGeom, max_contacts> contacts{};
    };

    // Collects the contacts of a robot geom and a static one. ODE hands the pairs over in the
    // order of its spaces' lists, which moved geoms reshuffle, so they are only gathered here
    // and turned into joints in a fixed order (add_contacts): a copy then steps exactly as the
    // original.
    static void near(void* data, dGeomID o1, dGeomID o2) {
        auto* self = static_cast<OdeRobot*>(data);
        if (dGeomGetSpace(o1) != self->robot_space_) std::swap(o1, o2);
        PairContacts p;
        p.count = dCollide(o1, o2, PairContacts::max_contacts, p.contacts.data(),
                           sizeof(dContactGeom));
        if (p.count <= 0) return;
        p.robot_key = key_of(o1);
        p.static_key = key_of(o2);
        p.robot = o1;
        p.other = o2;
        self->pending_.push_back(p);
    }

    // Contact joints for the gathered pairs, ordered by the geoms' creation; the bumpers'
    // touch and whether anything but the floor was met.
    void add_contacts() {
        std::sort(pending_.begin(), pending_.end(), [](const PairContacts& a, const PairContacts& b) {
            return a.robot_key != b.robot_key ? a.robot_key < b.robot_key
                                              : a.static_key < b.static_key;
        });
        for (const PairContacts& p : pending_) {
            const Part part = part_of(p.robot);
            const bool floor = dGeomGetClass(p.other) == dPlaneClass;
            if (!floor) blocked_ = true;
            if (part == left_bumper) touch_.left = true;
            if (part == right_bumper) touch_.right = true;
            const double mu =
                part == castor_part && floor ? settings_.castor_friction : settings_.friction;
            for (int i = 0; i < p.count; ++i) {
                dContact c{};
                c.surface.mode = dContactSoftERP | dContactSoftCFM | dContactApprox1;
                c.surface.mu = mu;
                c.surface.soft_erp = settings_.erp;
                c.surface.soft_cfm = settings_.cfm;
                c.geom = p.contacts[static_cast<std::size_t>(i)];
                const dJointID j = dJointCreateContact(world_, contacts_, &c);
                dJointAttach(j, dGeomGetBody(p.robot), dGeomGetBody(p.other));
            }
        }
    }

    // The body's pose, its yaw unwrapped to stay within pi of `previous_yaw`.
    Pose read_pose(double previous_yaw) const {
        const dReal* p = dBodyGetPosition(bodies_[0]);
        const dReal* r = dBodyGetRotation(bodies_[0]);
        const double yaw = std::atan2(r[4], r[0]);
        return {{p[0], p[1]}, previous_yaw + wrap_angle(yaw - previous_yaw)};
    }

    OdeSettings settings_;
    std::vector<Shape> shapes_;
    Pose pose_, reset_pose_;  // now (yaw unwrapped), and where reset() put the robot
    TouchReadings touch_;
    bool blocked_ = false;
    dWorldID world_ = nullptr;
    dThreadingImplementationID threading_ = nullptr;
    dSpaceID robot_space_ = nullptr, static_space_ = nullptr;
    dJointGroupID contacts_ = nullptr;
    std::array<dBodyID, 3> bodies_{};    // body, left wheel, right wheel
    std::array<dJointID, 2> hinges_{};  // left, right
    std::intptr_t next_serial_ = 0;
    std::vector<PairContacts> pending_;  // this sub-step's contacts, before they become joints
    // The wheel speeds of every step since reset, run-length coded (for clone()).
    std::vector<std::pair<WheelSpeeds, long long>> speed_runs_;
};

/// A NavConfig::physics that gives each environment its own ODE robot.
inline PhysicsFactory ode_physics(OdeSettings settings = {}) {
    return [settings] { return std::make_unique<OdeRobot>(settings); };
}

}  // namespace maskrl::envs::nav
