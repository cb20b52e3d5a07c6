// maskrl-contact-table: the measurements behind docs/nav-env.md's ODE sections, printed as
// Markdown tables: how many ODE sub-steps per control step (each count against 32), the
// contact scenarios in both models, and both models' speed side by side in one run.
//
//   build/tests/maskrl-contact-table [--quick] [--svg FILE]
//
// --quick skips the speed measurement; --svg draws the scenarios' paths in the three models
// (docs/img/contact-scenarios.svg).

#include <maskrl/envs/nav/nav_env.hpp>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <span>
#include <sstream>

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

void scenario_table(ContactModel model) {
    std::printf("### Contact scenarios, kinematic model (%s contact) against ODE (%d sub-steps)"
                "\n\n",
                std::string(contact_model_name(model)).c_str(), OdeSettings{}.substeps);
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

// One panel per scenario: the shapes near the robot, and the path of the robot's origin with
// its footprint at the end in each model (axes, rigid, ODE), each panel at its own scale (its
// bar is 10 cm).
std::string scenarios_svg() {
    const std::vector<Scenario> list = all_scenarios();
    constexpr double panel = 260;  // px per panel side
    constexpr int columns = 5;
    const int rows = static_cast<int>((list.size() + columns - 1) / columns);
    std::ostringstream o;
    o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << columns * panel << "' height='"
      << rows * panel + 40 << "' font-family='sans-serif' font-size='11'>\n"
      << "<rect width='100%' height='100%' fill='white'/>\n";
    const char* colour[3] = {"#d62728", "#1f77b4", "#2ca02c"};
    const char* label[3] = {"kinematic, axes contact", "kinematic, rigid contact", "ODE"};
    for (int m = 0; m < 3; ++m)
        o << "<rect x='" << 10 + 190 * m << "' y='" << rows * panel + 16
          << "' width='14' height='4' fill='" << colour[m] << "'/><text x='" << 28 + 190 * m
          << "' y='" << rows * panel + 22 << "'>" << label[m] << "</text>\n";
    for (std::size_t i = 0; i < list.size(); ++i) {
        const Scenario& sc = list[i];
        const std::array<Trace, 3> traces = {run_kinematic(sc, ContactModel::axes),
                                             run_kinematic(sc, ContactModel::rigid), run_ode(sc)};
        // the panel's centre: the middle of the box holding every path
        double lo_x = sc.start.position.x, hi_x = lo_x, lo_y = sc.start.position.y, hi_y = lo_y;
        for (const Trace& t : traces)
            for (const Pose& p : t.poses) {
                lo_x = std::min(lo_x, p.position.x), hi_x = std::max(hi_x, p.position.x);
                lo_y = std::min(lo_y, p.position.y), hi_y = std::max(hi_y, p.position.y);
            }
        const double cx = 0.5 * (lo_x + hi_x), cy = 0.5 * (lo_y + hi_y);
        // px per m: the paths plus the robot's reach on each side fill the panel
        const double extent = std::max(hi_x - lo_x, hi_y - lo_y) + 2.5 * robot_reach;
        const double scale = std::min(1500.0, (panel - 30) / extent);
        const double ox = panel * static_cast<double>(i % columns) + 0.5 * panel;
        const double oy = panel * static_cast<double>(i / columns) + 0.5 * panel + 8;
        const auto px = [&](Vec2 v) {
            char b[64];
            std::snprintf(b, sizeof b, "%.1f,%.1f", ox + scale * (v.x - cx), oy - scale * (v.y - cy));
            return std::string(b);
        };
        o << "<g><clipPath id='c" << i << "'><rect x='" << ox - 0.5 * panel + 2 << "' y='"
          << oy - 0.5 * panel + 12 << "' width='" << panel - 4 << "' height='" << panel - 16
          << "'/></clipPath>\n<text x='" << ox - 0.5 * panel + 6 << "' y='"
          << oy - 0.5 * panel + 8 << "'>" << sc.name << "</text>\n<g clip-path='url(#c" << i
          << ")'>\n";
        o << "<line x1='" << ox - 0.5 * panel + 8 << "' y1='" << oy + 0.5 * panel - 14
          << "' x2='" << ox - 0.5 * panel + 8 + 0.1 * scale << "' y2='" << oy + 0.5 * panel - 14
          << "' stroke='black' stroke-width='2'/>\n";
        for (const Shape& sh : sc.shapes) {
            if (sh.kind == ShapeKind::segment) {
                o << "<polyline points='" << px(sh.vertices[0]) << " " << px(sh.vertices[1])
                  << "' stroke='#555' stroke-width='3' fill='none'/>\n";
            } else if (sh.kind == ShapeKind::circle) {
                o << "<circle cx='" << ox + scale * (sh.center.x - cx) << "' cy='"
                  << oy - scale * (sh.center.y - cy) << "' r='" << scale * sh.radius
                  << "' fill='#bbb'/>\n";
            } else {
                o << "<polygon points='";
                for (int k = 0; k < sh.vertex_count; ++k)
                    o << px(sh.vertices[static_cast<std::size_t>(k)]) << " ";
                o << "' fill='#bbb'/>\n";
            }
        }
        for (int m = 0; m < 3; ++m) {
            const Trace& t = traces[static_cast<std::size_t>(m)];
            o << "<polyline points='" << px(sc.start.position);
            for (const Pose& p : t.poses) o << " " << px(p.position);
            o << "' stroke='" << colour[m] << "' stroke-width='1.5' fill='none'/>\n";
            const RobotShape r = robot_shape(t.poses.back());
            o << "<polygon points='";
            for (const Vec2& v : r.body) o << px(v) << " ";
            o << "' fill='none' stroke='" << colour[m] << "' stroke-width='1'/>\n";
        }
        o << "</g></g>\n";
    }
    o << "</svg>\n";
    return o.str();
}

}  // namespace

int main(int argc, char** argv) {
    bool quick = false;
    const char* svg_path = nullptr;
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--quick") == 0) {
            quick = true;
        } else if (std::strcmp(argv[i], "--svg") == 0 && i + 1 < argc) {
            svg_path = argv[++i];
        } else {
            std::fprintf(stderr, "usage: maskrl-contact-table [--quick] [--svg FILE]\n");
            return 2;
        }
    }
    if (svg_path) {
        std::ofstream f(svg_path);
        f << scenarios_svg();
        if (!f) {
            std::fprintf(stderr, "maskrl-contact-table: could not write %s\n", svg_path);
            return 1;
        }
    }
    substep_table();
    scenario_table(ContactModel::axes);
    scenario_table(ContactModel::rigid);
    if (!quick) speed_table();
    return 0;
}
