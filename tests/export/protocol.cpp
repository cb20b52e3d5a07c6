// The evaluation protocol (6 sets x N maps, evaluation seed 20261212, sampled actions under the
// agent's mask) driven three ways for each of two agents: by the library's policy, and by the
// agent exported as C with float32 and with int8 weights, called through a small bridge that
// hands each step's observation, mask and a uniform draw of the episode's generator to the C
// function. The agents: the shipped one (models/nav-advanced.mrl, the tuned preset: actor
// 256 x 256, a decision every 4 steps, the stall escape it records for evaluation), and the
// small one (models/nav-small64.mrl, actor 64 x 64, a decision every 4 steps, evaluated with
// the stall escape as docs/RESULTS.md's recipe).
//
//     build/tests/maskrl-export-protocol [maps per set, default 100]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "agent.hpp"
#include "evaluate.hpp"

extern "C" {
#include "nav_policy.h"
#include "nav_policy_q8.h"
#include "nav_small.h"
#include "nav_small_q8.h"
}

using namespace nav_example;

namespace {

/// An exported C sampler as a NavPolicy: u from the episode's generator, as the library draws.
template <int (*Sample)(const float*, const unsigned char*, const float*, int*),
          int (*Greedy)(const float*, const unsigned char*, int*)>
NavPolicy bridge(const char* name) {
    return NavPolicy(
        [](const float* obs, const unsigned char* mask, maskrl::Rng& rng, bool deterministic) {
            int action = -1;
            const float u = static_cast<float>(rng.uniform());
            const int rc = deterministic ? Greedy(obs, mask, &action) : Sample(obs, mask, &u, &action);
            if (rc != 0) throw std::runtime_error("exported policy: every action masked");
            return action;
        },
        name);
}

}  // namespace

int main(int argc, char** argv) {
    const int per_set = argc > 1 ? std::atoi(argv[1]) : 100;
    if (per_set < 1 || per_set > 100000) {
        std::fprintf(stderr, "maps per set: '%s', expected 1 to 100000\n", argv[1]);
        return 2;
    }
    std::printf("%-32s %8s %9s %10s %14s\n", "agent / policy", "episodes", "success", "reward",
                "contact steps");
    const auto run = [&](const char* label, const std::string& file, bool stall_escape,
                         const NavPolicy& c_float, const NavPolicy& c_int8) {
        const LoadedAgent agent = load_agent(file);
        NavEvaluateOptions o;
        o.seed = 20261212;
        o.episodes_per_set = per_set;
        o.mask = agent.mask;
        o.decision_steps = agent.decision_steps;
        o.stall_escape = stall_escape;
        o.progress_seconds = 0;
        for (const NavPolicy* p : {&agent.policy, &c_float, &c_int8}) {
            const json r = eval_report(evaluate(*p, o));
            std::printf("%-32s %8d %8.1f%% %10.1f %14.1f\n",
                        (std::string(label) + " / " + p->kind()).c_str(),
                        r["overall"]["episodes"].get<int>(),
                        100 * r["overall"]["success_rate"].get<double>(),
                        r["overall"]["reward_mean"].get<double>(),
                        r["overall"]["collision_steps_mean"].get<double>());
        }
    };
    const std::string models = std::string(MASKRL_SOURCE_DIR) + "/models/";
    run("shipped (256 x 256, escape)", models + "nav-advanced.mrl", true,
        bridge<nav_policy_act_sample, nav_policy_act_greedy>("C float32"),
        bridge<nav_policy_q8_act_sample, nav_policy_q8_act_greedy>("C int8"));
    run("small (64 x 64, escape)", models + "nav-small64.mrl", true,
        bridge<nav_small_act_sample, nav_small_act_greedy>("C float32"),
        bridge<nav_small_q8_act_sample, nav_small_q8_act_greedy>("C int8"));
    return 0;
}
