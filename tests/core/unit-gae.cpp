#include <doctest/doctest.h>

#include <vector>

#include "maskrl/gae.hpp"

using namespace maskrl;

TEST_CASE("gae: hand-worked rollout with a termination and a truncation") {
    // One environment, five steps: s0 s1 [terminated] s2 s3 [truncated] s4, then last value.
    const float gamma = 0.9f, lambda = 0.5f;
    std::vector<float> rewards = {1, 2, 3, 4, 5};
    std::vector<float> values = {0.5f, 1.0f, 1.5f, 2.0f, 2.5f};
    std::vector<StepEnd> ends = {StepEnd::none, StepEnd::terminated, StepEnd::none,
                                 StepEnd::truncated, StepEnd::none};
    std::vector<float> bootstrap = {0, 0, 0, 10.0f, 0};  // V(final obs) at the truncation
    std::vector<float> last = {3.0f};
    std::vector<float> adv(5), ret(5);
    compute_gae(rewards, values, ends, bootstrap, last, 1, gamma, lambda, adv, ret);
    // t4: delta = 5 + .9*3 - 2.5 = 5.2; A4 = 5.2
    // t3 (truncated): delta = 4 + .9*10 - 2 = 11; A3 = 11 (no carry past the cut)
    // t2: delta = 3 + .9*2 - 1.5 = 3.3; A2 = 3.3 + .45*11 = 8.25
    // t1 (terminated): delta = 2 - 1 = 1; A1 = 1
    // t0: delta = 1 + .9*1 - .5 = 1.4; A0 = 1.4 + .45*1 = 1.85
    const float expected[] = {1.85f, 1.0f, 8.25f, 11.0f, 5.2f};
    for (int t = 0; t < 5; ++t) {
        CHECK(adv[t] == doctest::Approx(expected[t]));
        CHECK(ret[t] == doctest::Approx(expected[t] + values[t]));
    }
}

TEST_CASE("gae: two interleaved environments are independent") {
    // step-major: index t * 2 + e; env 0 terminates at t0, env 1 never ends.
    std::vector<float> rewards = {1, 0, 1, 0}, values = {0, 0, 0, 0}, bootstrap(4, 0);
    std::vector<StepEnd> ends = {StepEnd::terminated, StepEnd::none, StepEnd::none,
                                 StepEnd::none};
    std::vector<float> last = {100.0f, 2.0f}, adv(4), ret(4);
    compute_gae(rewards, values, ends, bootstrap, last, 2, 1.0f, 1.0f, adv, ret);
    CHECK(adv[0] == doctest::Approx(1.0));    // env 0, t0: terminated, ignores the future
    CHECK(adv[2] == doctest::Approx(101.0));  // env 0, t1: 1 + last value 100
    CHECK(adv[1] == doctest::Approx(2.0));    // env 1: 0 + 0 + last value 2
    CHECK(adv[3] == doctest::Approx(2.0));
    std::vector<float> wrong(3);
    CHECK_THROWS_AS(compute_gae(rewards, values, ends, bootstrap, last, 2, 1, 1, wrong, ret),
                    std::invalid_argument);
}
