// Time per decision of the shipped agent (actor 48 x 256 x 256 x 5, tanh) and of the small one
// (48 x 64 x 64 x 5) exported as C, float32 and int8, against the library's one-observation
// inference, on the same observation and mask.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <catch2/catch.hpp>

#include <array>
#include <maskrl/checkpoint.hpp>
#include <maskrl/random.hpp>
#include <string>

extern "C" {
#include "nav_policy.h"
#include "nav_policy_q8.h"
#include "nav_small.h"
#include "nav_small_q8.h"
}

namespace {

std::array<float, nav_policy_OBSERVATIONS> observation() {
    maskrl::Rng rng(5);
    std::array<float, nav_policy_OBSERVATIONS> o{};
    for (float& x : o) x = static_cast<float>(rng.uniform());
    return o;
}

const unsigned char mask[nav_policy_MASK_SIZE] = {1, 0, 1, 1, 1};

/// One decision of an exported policy's greedy act function.
void bench_decision(const char* name, int (*act)(const float*, const unsigned char*, int*)) {
    const auto o = observation();
    BENCHMARK(name) {
        int a = -1;
        act(o.data(), mask, &a);
        return a;
    };
}

}  // namespace

TEST_CASE("export/c-float32-decision") {
    bench_decision("export/c-float32-decision", nav_policy_act_greedy);
}
TEST_CASE("export/c-int8-decision") { bench_decision("export/c-int8-decision", nav_policy_q8_act_greedy); }
TEST_CASE("export/c-small-float32-decision") {
    bench_decision("export/c-small-float32-decision", nav_small_act_greedy);
}
TEST_CASE("export/c-small-int8-decision") {
    bench_decision("export/c-small-int8-decision", nav_small_q8_act_greedy);
}

TEST_CASE("export/library-decision") {
    const auto policy = maskrl::load_policy(
        maskrl::read_checkpoint_file(std::string(MASKRL_SOURCE_DIR) + "/models/nav-advanced.mrl"),
        "nav-advanced.mrl");
    const auto o = observation();
    const std::array<bool, nav_policy_MASK_SIZE> allowed{true, false, true, true, true};
    BENCHMARK("export/library-decision") { return policy.act_greedy(o, allowed); };
}
