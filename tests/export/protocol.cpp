// The evaluation protocol (6 sets x N maps, evaluation seed 20261212, sampled actions under the
// agent's mask) driven three ways: by the library's policy, and by the shipped agent exported as
// C with float32 and with int8 weights, called through a small bridge that hands each step's
// observation, mask and a uniform draw of the episode's generator to the C function.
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
    const LoadedAgent agent = load_agent(default_agent_path());
    EvalOptions o;
    o.seed = 20261212;
    o.episodes_per_set = per_set;
    o.mask = agent.mask;
    o.decision_steps = agent.decision_steps;
    o.stall_escape = agent.stall_escape;
    o.progress_seconds = 0;
    const NavPolicy policies[] = {agent.policy,
                                  bridge<nav_policy_act_sample, nav_policy_act_greedy>("C float32"),
                                  bridge<nav_policy_q8_act_sample, nav_policy_q8_act_greedy>("C int8")};
    std::printf("%-10s %8s %9s %10s %14s\n", "policy", "episodes", "success", "reward", "contact steps");
    for (const NavPolicy& p : policies) {
        const json r = eval_report(evaluate(p, o));
        std::printf("%-10s %8d %8.1f%% %10.1f %14.1f\n", p.kind().c_str(),
                    r["overall"]["episodes"].get<int>(),
                    100 * r["overall"]["success_rate"].get<double>(),
                    r["overall"]["reward_mean"].get<double>(),
                    r["overall"]["collision_steps_mean"].get<double>());
    }
    return 0;
}
