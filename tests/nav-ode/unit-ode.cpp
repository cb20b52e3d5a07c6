// The ODE model of the robot (maskrl/envs/nav/ode_robot.hpp): free driving against the exact
// kinematics, determinism, copies, the contact scenarios in both models, and NavEnv on it.

#include <doctest/doctest.h>

#include <maskrl/envs/nav/nav_env.hpp>

#include <array>
#include <span>
#include <thread>
#include <vector>

#include "contact_scenarios.hpp"

using namespace contact_scenarios;

TEST_CASE("ode robot: driving straight covers the commanded distance and keeps its heading") {
    // 156 control steps (4.992 s) at 1 rad/s: the exact kinematics give 0.19968 m.
    const Pose p = ode_free_drive({1.0, 1.0}, 156);
    const double commanded = linear_speed({1.0, 1.0}) * 156 * step_seconds;
    CHECK(std::abs(p.position.x - commanded) < 0.002 * commanded);
    CHECK(std::abs(p.position.y) < 1e-5);
    CHECK(std::abs(degrees(p.yaw)) < 0.01);
    // Backwards the same.
    const Pose b = ode_free_drive({-1.0, -1.0}, 156);
    CHECK(std::abs(b.position.x + commanded) < 0.002 * commanded);
}

TEST_CASE("ode robot: turning in place turns the commanded way, slower than the kinematics") {
    // 75 steps (2.4 s) at (-1, +1): the kinematics turn 91.7 degrees. The cylinder wheels
    // touch the floor along their 2 cm width and scrub, so ODE turns about 86 % of that
    // (docs/nav-env.md); the origin stays where it was.
    const Pose p = ode_free_drive({-1.0, 1.0}, 75);
    const double exact = turn_rate({-1.0, 1.0}) * 75 * step_seconds;
    CHECK(p.yaw > 0.8 * exact);
    CHECK(p.yaw < 0.9 * exact);
    CHECK(length(p.position) < 1e-4);
    const Pose q = ode_free_drive({1.0, -1.0}, 75);
    CHECK(q.yaw == doctest::Approx(-p.yaw).epsilon(1e-6));
}

TEST_CASE("ode robot: the same scenario twice gives the same bits, and so does a copy") {
    const std::vector<Scenario> list = all_scenarios();
    for (const Scenario& s : list) {
        CAPTURE(s.name);
        const Trace a = run_ode(s), b = run_ode(s);
        REQUIRE(a.poses.size() == s.actions.size());
        for (std::size_t i = 0; i < a.poses.size(); ++i) {
            REQUIRE(a.poses[i] == b.poses[i]);
            REQUIRE(a.touch[i].left == b.touch[i].left);
            REQUIRE(a.touch[i].right == b.touch[i].right);
        }
    }
    // A copy taken while pressed on the box face carries on exactly.
    const Scenario& s = list[1];
    World world;
    world.assign(s.shapes);
    OdeRobot robot;
    robot.reset(world, s.start);
    Pose pose = s.start;
    WheelSpeeds w;
    const std::size_t half = 3 * s.actions.size() / 4;
    for (std::size_t i = 0; i < half; ++i) robot.step(pose, w = apply_action(w, s.actions[i]));
    REQUIRE(robot.touch().left);
    const auto copy = robot.clone();
    Pose pose_copy = pose;
    for (std::size_t i = half; i < s.actions.size(); ++i) {
        w = apply_action(w, s.actions[i]);
        robot.step(pose, w);
        copy->step(pose_copy, w);
        REQUIRE(pose == pose_copy);
    }
}

TEST_CASE("contact scenarios: head-on, both models stop at the obstacle with both bumpers on") {
    const std::vector<Scenario> list = all_scenarios();
    // head-on into the wall at x = 1.8: the bumpers' front is 0.0625 ahead of the origin.
    for (int k = 0; k < 2; ++k) {
        const Scenario& s = list[static_cast<std::size_t>(k)];
        CAPTURE(s.name);
        const double contact_x = (k == 0 ? 1.8 : 0.15) - (bumper_x + bumper_radius);
        const Trace kin = run_kinematic(s), ode = run_ode(s);
        // Before the bumpers reach it: no touch in either model.
        CHECK_FALSE(any(kin.touch[0]));
        CHECK_FALSE(any(ode.touch[0]));
        // Pressing (the last step of full speed forward): in contact, both bumpers at 1, within
        // 0.5 mm of the contact pose (ODE's soft contacts sink in a little).
        const std::size_t pressing = k == 0 ? 63 : s.actions.size() - 1;
        for (const Trace* t : {&kin, &ode}) {
            CHECK(t->touch[pressing].left);
            CHECK(t->touch[pressing].right);
            CHECK(std::abs(t->poses[pressing].position.x - contact_x) < 5e-4);
            CHECK(std::abs(t->poses[pressing].position.y) < 1e-6);
        }
        if (k == 0) {
            // Backing off clears the touch in both.
            CHECK_FALSE(any(kin.touch.back()));
            CHECK_FALSE(any(ode.touch.back()));
        }
    }
}

TEST_CASE("contact scenarios: a turn that a rear corner blocks in the kinematic model") {
    // The kinematic model refuses the turn; ODE turns, pushed away from the obstacle. The
    // numbers of docs/nav-env.md's table come from maskrl-contact-table.
    const std::vector<Scenario> list = all_scenarios();
    for (std::size_t k : {std::size_t{6}, std::size_t{7}}) {
        const Scenario& s = list[k];
        CAPTURE(s.name);
        const Trace kin = run_kinematic(s), ode = run_ode(s);
        CHECK(std::abs(kin.poses.back().yaw) < radians(1.0));
        CHECK(ode.poses.back().yaw > radians(45.0));
        // No bumper covers the rear corner: neither model reports a touch.
        for (std::size_t i = 0; i < s.actions.size(); ++i) {
            CHECK_FALSE(any(kin.touch[i]));
            CHECK_FALSE(any(ode.touch[i]));
        }
    }
}

TEST_CASE("ode robot: NavEnv on ODE gives the same episode for the same seed, and so do copies") {
    using maskrl::envs::nav::NavConfig;
    using maskrl::envs::nav::NavEnv;
    NavConfig c;
    c.difficulty = maskrl::envs::nav::training_curriculum[5].difficulty;
    c.physics = ode_physics();
    NavEnv a(c), b(c);
    std::array<float, NavEnv::observation_size> oa{}, ob{};
    a.reset(17, oa);
    b.reset(17, ob);
    maskrl::Rng rng(3);
    bool moved = false;
    for (int i = 0; i < 300; ++i) {
        const auto m = a.action_mask();
        int action = no_action;
        for (int tries = 0; tries < 8; ++tries) {
            const int pick = static_cast<int>(rng.below(5));
            if (m.allowed(pick)) {
                action = pick;
                break;
            }
        }
        const auto ra = a.step(action, oa);
        const auto rb = b.step(action, ob);
        REQUIRE(a.pose() == b.pose());
        REQUIRE(oa == ob);
        REQUIRE(ra.reward == rb.reward);
        moved = moved || !(a.pose() == a.map().robot_pose());
        if (i == 150) {
            NavEnv copy = a;  // the copy's physics is a clone: it carries on exactly
            std::array<float, NavEnv::observation_size> oc{}, od{};
            for (int j = 0; j < 20; ++j) {
                copy.step(forward, oc);
                NavEnv again = copy;
                again.step(no_action, od);
                copy.step(no_action, oc);
                CAPTURE(j);
                CAPTURE(again.pose().position.x - copy.pose().position.x);
                CAPTURE(again.pose().yaw - copy.pose().yaw);
                CAPTURE(copy.episode().steps);
                REQUIRE(again.pose() == copy.pose());
            }
        }
        if (ra.terminated || ra.truncated) break;
    }
    CHECK(moved);
}

TEST_CASE("ode robot: robots stepping on several threads at once give the serial results") {
    // Each world has its own stepping "threading implementation"; with ODE's shared default,
    // two worlds stepping at once fail an internal assertion.
    using maskrl::envs::nav::NavConfig;
    using maskrl::envs::nav::NavEnv;
    NavConfig c = NavConfig::evaluation();
    c.physics = ode_physics();
    const auto maps = maskrl::envs::nav::evaluation_maps(20261212);
    constexpr int n = 4;
    std::vector<NavEnv> envs(n, NavEnv(c));
    std::vector<std::array<float, NavEnv::observation_size>> obs(n);
    const auto run = [&](int i) {
        envs[static_cast<std::size_t>(i)].reset(maps[static_cast<std::size_t>(100 * i + 50)],
                                                 static_cast<std::uint64_t>(i), obs[i]);
        maskrl::Rng rng(static_cast<std::uint64_t>(i));
        for (int k = 0; k < 250; ++k)
            envs[static_cast<std::size_t>(i)].step(static_cast<int>(rng.below(5)), obs[i]);
    };
    std::vector<std::thread> threads;
    for (int i = 0; i < n; ++i) threads.emplace_back(run, i);
    for (auto& t : threads) t.join();
    std::vector<Pose> parallel;
    for (const NavEnv& e : envs) parallel.push_back(e.pose());
    for (int i = 0; i < n; ++i) {
        run(i);
        CHECK(envs[static_cast<std::size_t>(i)].pose() == parallel[static_cast<std::size_t>(i)]);
    }
}

TEST_CASE("contact scenarios: the rigid contact turns past a rear corner and slides as ODE does") {
    const std::vector<Scenario> list = all_scenarios();
    // Turning with a rear corner on a box or a chair leg: the rigid model turns (not wedged),
    // pushed away from the obstacle, and ends within 1 cm of ODE's position. (Its heading runs
    // ahead of ODE's, which turns at about 86 % of the kinematic rate even in free space.)
    for (std::size_t k : {std::size_t{6}, std::size_t{7}}) {
        const Scenario& s = list[k];
        CAPTURE(s.name);
        const Trace rigid = run_kinematic(s, ContactModel::rigid), ode = run_ode(s);
        CHECK(rigid.poses.back().yaw > radians(90.0));
        CHECK(rigid.poses.back().position.x > 0.01);  // away from the face at x < -0.05
        CHECK(compare(rigid, ode).final_position < 0.01);
    }
    // Glancing at 20 and 60 degrees into a box face aligned with the arena: ODE slides along
    // the face; the rigid model ends within 2 mm and 0.5 degrees of it (the axes model 12 cm).
    for (std::size_t k : {std::size_t{2}, std::size_t{4}}) {
        const Scenario& s = list[k];
        CAPTURE(s.name);
        const Divergence rigid = compare(run_kinematic(s, ContactModel::rigid), run_ode(s));
        CHECK(rigid.final_position < 0.002);
        CHECK(rigid.final_yaw < radians(0.5));
        const Divergence axes = compare(run_kinematic(s, ContactModel::axes), run_ode(s));
        CHECK(axes.final_position > 0.1);
    }
}
