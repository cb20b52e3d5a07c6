// `maskrl-nav search` end to end with the shipped agent: a short search on a fixed seed that
// must find the duck, and the same seed giving the same search.json whatever the threads.

#include <doctest/doctest.h>

#include <string>

#include "agent.hpp"
#include "search/run_searches.hpp"

using namespace nav_example;

TEST_CASE("search example: the shipped agent finds the duck on a fixed seed") {
    // as `maskrl-nav search` runs it: the agent's decision rate and stall escape
    const LoadedAgent shipped = load_agent(std::string(MASKRL_MODELS_DIR) + "/nav-advanced.mrl");
    const NavPolicy& agent = shipped.policy;
    SearchOptions o;
    o.decision_steps = shipped.decision_steps;
    o.stall_escape = shipped.stall_escape;
    o.seed = 7;  // both maps of this seed are found, in 3 211 and 7 157 steps
    o.maps = 2;
    o.threads = 1;
    o.pictures = 1;
    o.progress_seconds = 0;
    const auto runs = run_searches(agent, o);
    REQUIRE(runs.size() == 2);
    for (const auto& run : runs) {
        CHECK(run.result.success);
        CHECK(run.result.first_detection_step >= 0);
        CHECK(run.result.exploration_targets >= 1);
        // The duck is a 0.08 m object: the fused estimate ends within a few centimetres.
        CHECK(run.result.estimate_error >= 0.0);
        CHECK(run.result.estimate_error < 0.05);
        CHECK(run.result.explored_fraction > 0.1);
    }
    CHECK(runs[0].trace);
    CHECK_FALSE(runs[1].trace);
    const json report = search_report(runs);
    CHECK(report["success_rate"].get<double>() == 1.0);
    for (const char* key :
         {"episodes", "success_rate", "steps_mean", "steps_std", "explored_fraction_mean"})
        CHECK(report.contains(key));

    // The same seed gives the same report, with two threads as with one.
    o.threads = 2;
    CHECK(search_report(run_searches(agent, o)).dump() == report.dump());
}
