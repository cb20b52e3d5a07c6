// maskrl-contact-table: the measurements behind docs/nav-env.md's ODE sections, printed as
// Markdown tables: how many ODE sub-steps per control step (each count against 32), the
// contact scenarios in both models, and both models' speed side by side in one run.
//
//   build/tests/maskrl-contact-table [--quick]
//
// --quick skips the speed measurement.

#include <maskrl/envs/nav/nav_env.hpp>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <span>

#include "contact_scenarios.hpp"

using namespace contact_scenarios;

namespace {

void substep_table() {
    std::printf("### ODE sub-steps per 32 ms control step\n\n");
    std::printf("| sub-steps | straight 4.992 s (m; exact 0.19968) | turn in place 2.4 s (deg; "
                "kinematic 91.67) | worst scenario position vs 32 (mm) | worst heading vs 32 "
                "(deg) | touch agreement vs 32 (worst) | ODE messages |\n");
    std::printf("|---|---|---|---|---|---|---|\n");
    const std::vector<Scenario> list = all_scenarios();
    OdeSettings fine;
    fine.substeps = 32;
    std::vector<Trace> reference;
    for (const Scenario& s : list) reference.push_back(run_ode(s, fine));
    for (int n : {1, 2, 4, 8, 16}) {
        OdeSettings st;
        st.substeps = n;
        const long long messages = ode_message_count();
        const Pose straight = ode_free_drive({1.0, 1.0}, 156, st);
        const Pose turn = ode_free_drive({-1.0, 1.0}, 75, st);
        double worst_position = 0.0, worst_yaw = 0.0, worst_touch = 1.0;
        for (std::size_t i = 0; i < list.size(); ++i) {
            const Divergence d = compare(reference[i], run_ode(list[i], st));
            worst_position = std::max(worst_position, d.max_position);
            worst_yaw = std::max(worst_yaw, d.max_yaw);
            worst_touch = std::min(worst_touch, d.touch_agreement);
        }
        std::printf("| %d | %.5f | %.2f | %.2f | %.2f | %.1f %% | %lld |\n", n,
                    straight.position.x, degrees(turn.yaw), 1e3 * worst_position,
                    degrees(worst_yaw), 100.0 * worst_touch, ode_message_count() - messages);
    }
    std::printf("\n");
}

const char* contact_name(ContactModel m) { return m == ContactModel::rigid ? "rigid" : "axes"; }

void scenario_table(ContactModel model) {
    std::printf("### Contact scenarios, kinematic model (%s contact) against ODE (%d sub-steps)"
                "\n\n",
                contact_name(model), OdeSettings{}.substeps);
    std::printf("| scenario | steps | end pose, kinematic (x, y m; yaw deg) | end pose, ODE | "
                "largest gap (mm) | end gap (mm) | largest heading gap (deg) | steps touching, "
                "kinematic / ODE | touch agreement |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|\n");
    for (const Scenario& s : all_scenarios()) {
        const Trace kin = run_kinematic(s, model), ode = run_ode(s);
        const Divergence d = compare(kin, ode);
        const Pose& a = kin.poses.back();
        const Pose& b = ode.poses.back();
        std::printf("| %s | %zu | %.4f, %.4f; %.1f | %.4f, %.4f; %.1f | %.1f | %.1f | %.1f | "
                    "%d / %d | %.1f %% |\n",
                    s.name.c_str(), s.actions.size(), a.position.x, a.position.y,
                    degrees(a.yaw), b.position.x, b.position.y, degrees(b.yaw),
                    1e3 * d.max_position, 1e3 * d.final_position, degrees(d.max_yaw),
                    d.touch_steps_a, d.touch_steps_b, 100.0 * d.touch_agreement);
    }
    std::printf("\n");
}

// NavEnv control steps per second on one core: training settings, last curriculum stage's maps
// (random, 25 obstacles), uniformly random allowed actions under the advanced mask, resets
// included; `steps` timed after 500 warm-up steps.
double env_steps_per_second(maskrl::envs::nav::PhysicsFactory physics, int steps,
                            ContactModel contact = ContactModel::axes) {
    using maskrl::envs::nav::NavConfig;
    using maskrl::envs::nav::NavEnv;
    NavConfig c;
    c.difficulty = maskrl::envs::nav::training_curriculum[5].difficulty;
    c.physics = std::move(physics);
    c.contact = contact;
    NavEnv env(c);
    std::array<float, NavEnv::observation_size> obs{};
    std::uint64_t seed = 1;
    env.reset(seed, obs);
    maskrl::Rng rng(7);
    auto run = [&](int n) {
        for (int i = 0; i < n; ++i) {
            const auto m = env.action_mask();
            int pick = static_cast<int>(rng.below(static_cast<std::uint64_t>(m.count())));
            int action = no_action;
            for (int a = 0; a < NavEnv::action_count; ++a)
                if (m.allowed(a) && pick-- == 0) action = a;
            const auto r = env.step(action, obs);
            if (r.terminated || r.truncated) env.reset(++seed, obs);
        }
    };
    run(500);
    const auto t0 = std::chrono::steady_clock::now();
    run(steps);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return steps / seconds;
}

void speed_table() {
    std::printf("### Speed, one core, same run\n\n");
    std::printf("| model | NavEnv control steps/s | µs per step |\n|---|---|---|\n");
    for (int round = 0; round < 3; ++round) {
        const double kin = env_steps_per_second({}, 200000);
        const double rigid = env_steps_per_second({}, 200000, ContactModel::rigid);
        const double ode = env_steps_per_second(ode_physics(), 5000);
        std::printf("| kinematic, axes contact (round %d) | %.0f | %.2f |\n", round + 1, kin,
                    1e6 / kin);
        std::printf("| kinematic, rigid contact (round %d) | %.0f | %.2f |\n", round + 1, rigid,
                    1e6 / rigid);
        std::printf("| ODE, %d sub-steps (round %d) | %.0f | %.1f |\n", OdeSettings{}.substeps,
                    round + 1, ode, 1e6 / ode);
    }
    std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
    const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
    if (argc > 1 && !quick) {
        std::fprintf(stderr, "usage: maskrl-contact-table [--quick]\n");
        return 2;
    }
    substep_table();
    scenario_table(ContactModel::axes);
    scenario_table(ContactModel::rigid);
    if (!quick) speed_table();
    return 0;
}
