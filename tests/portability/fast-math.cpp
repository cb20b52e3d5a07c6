// The library's NaN and infinity guards in a program built with -ffast-math.
//
// A user may build their trainer with -ffast-math (or -Ofast). That lets the compiler assume no
// value is NaN or infinite and fold std::isfinite and Eigen's allFinite to "true", which would
// switch off every guard below. This file is compiled with -ffast-math and without the
// library's precompiled instances (their code is compiled here, under these flags), and checks
// that each guard still fires.

#ifndef __FAST_MATH__
#error "this file checks the library under -ffast-math: compile it with that flag"
#endif

#include <doctest/doctest.h>

#include <cstring>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "maskrl/checkpoint.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/environment.hpp"
#include "maskrl/network_config.hpp"
#include "maskrl/observation_normalizer.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/ppo_update.hpp"

using namespace maskrl;

namespace {

// The values arrive from memory the compiler cannot see through, as a diverged network's or
// a corrupt file's would.
volatile float volatile_nan = std::numeric_limits<float>::quiet_NaN();
volatile float volatile_inf = std::numeric_limits<float>::infinity();

float nan_value() { return volatile_nan; }
float inf_value() { return volatile_inf; }

}  // namespace

TEST_CASE("fast-math: the bit tests tell NaN and infinity from numbers") {
    CHECK_FALSE(detail::is_finite(nan_value()));
    CHECK_FALSE(detail::is_finite(-inf_value()));
    CHECK_FALSE(detail::is_finite(static_cast<double>(nan_value())));
    CHECK(detail::is_finite(std::numeric_limits<float>::max()));
    CHECK(detail::is_finite(std::numeric_limits<float>::denorm_min()));
    CHECK(detail::is_finite(-0.0));
    Matrix m = Matrix::Ones(5, 3);
    CHECK(detail::all_finite(m));
    m(4, 2) = inf_value();
    CHECK_FALSE(detail::all_finite(m));
    CHECK_FALSE(detail::all_finite(m.rightCols(1)));
    CHECK(detail::all_finite(m.leftCols(2)));
}

TEST_CASE("fast-math: the masked distribution refuses a NaN or infinite logit") {
    MaskedCategorical dist;
    Matrix logits = Matrix::Zero(4, 2);
    MaskMatrix mask = MaskMatrix::Constant(4, 2, true);
    logits(2, 1) = nan_value();
    CHECK_THROWS_WITH_AS(dist.compute(logits, mask), doctest::Contains("sample 1 has a non-finite"),
                         NonFiniteError);
    logits(2, 1) = inf_value();
    CHECK_THROWS_AS(dist.compute(logits, mask), NonFiniteError);
    // a masked logit may be anything: it gets probability exactly 0
    mask(2, 1) = false;
    dist.compute(logits, mask);
    CHECK(dist.probs()(2, 1) == 0.0f);
    CHECK(dist.probs().col(1).sum() == doctest::Approx(1.0));
    CHECK(detail::is_finite(dist.entropy(1)));
    CHECK(dist.argmax(1) != 2);
    // a row with nothing allowed is refused, not turned into a distribution of NaNs
    mask.col(0).setConstant(false);
    CHECK_THROWS_WITH_AS(dist.compute(logits, mask), doctest::Contains("every action masked"),
                         std::invalid_argument);
}

TEST_CASE("fast-math: the policy refuses a NaN observation, one at a time and in a batch") {
    const ActorCritic policy(3, 2, NetworkConfig{{8}, {8}, Activation::tanh});
    const std::vector<float> observation = {0.5f, nan_value(), 0.0f};
    const bool open[2] = {true, true};
    CHECK_THROWS_WITH_AS(policy.act_greedy(observation, std::span<const bool>(open, 2)),
                         doctest::Contains("observation entry 1 is not finite"), NonFiniteError);
    Matrix batch = Matrix::Zero(3, 4);
    batch(0, 3) = inf_value();
    const MaskMatrix masks = MaskMatrix::Constant(2, 4, true);
    ActorCritic copy = policy;
    Rng rng(1);
    std::vector<int> actions(4);
    CHECK_THROWS_WITH_AS(copy.act(batch, masks, rng, false, actions),
                         doctest::Contains("a NaN or infinite observation value"), NonFiniteError);
}

TEST_CASE("fast-math: the observation statistics refuse a NaN, in updates and in files") {
    ObservationNormalizer n(2, 10.0f);
    Matrix batch = Matrix::Ones(2, 3);
    batch(1, 0) = nan_value();
    const double count = n.count();
    CHECK_THROWS_AS(n.update(batch), NonFiniteError);
    CHECK(n.count() == count);  // left as they were
    Matrix out;
    CHECK_THROWS_AS(n.normalize(batch, out), NonFiniteError);
    n.update(Matrix::Ones(2, 3));
    std::string bytes = n.encode();
    const double nan_mean = std::numeric_limits<double>::quiet_NaN();
    std::memcpy(bytes.data() + 8 * 3, &nan_mean, 8);  // the first mean
    CHECK_THROWS_WITH_AS(ObservationNormalizer::decode(bytes, 2, "stats"),
                         doctest::Contains("a non-finite mean"), std::invalid_argument);
    CHECK_THROWS_AS(ObservationNormalizer(2, nan_value()), std::invalid_argument);
}

TEST_CASE("fast-math: a NaN loss or gradient stops the update") {
    MinibatchLoss loss;
    loss.value_loss = nan_value();
    CHECK_THROWS_WITH_AS(detail::check_finite(loss, "PPO update 3"),
                         doctest::Contains("PPO update 3: non-finite loss"), NonFiniteLossError);
    const PpoConfig config;
    CHECK_THROWS_WITH_AS(detail::clip_scales(config, 1.0, static_cast<double>(inf_value()), "u"),
                         doctest::Contains("non-finite gradient (critic)"), NonFiniteLossError);
}

TEST_CASE("fast-math: settings refuse NaN") {
    PpoConfig config;
    config.clip_range = nan_value();
    CHECK_THROWS_WITH_AS(config.validate(), doctest::Contains("clip_range"),
                         std::invalid_argument);
    CHECK_THROWS_AS(checked_policy_head_gain(nan_value(), "test"), std::invalid_argument);
}

TEST_CASE("fast-math: a checkpoint with a NaN parameter is refused") {
    Mlp net({2, 3, 1}, Activation::relu);
    net.parameters()(4) = nan_value();
    CHECK_THROWS_WITH_AS(decode_mlp(encode_mlp(net), "net"),
                         doctest::Contains("non-finite parameter at index 4"), CheckpointError);
}

TEST_CASE("fast-math: an environment's NaN reward or observation is refused") {
    const std::vector<float> observation = {0.0f, inf_value()};
    const auto name = [] { return std::string("env"); };
    CHECK_THROWS_WITH_AS(detail::check_finite_step(observation, 0.0f, 7, name),
                         doctest::Contains("observation (entry 1) at episode step 7"),
                         NonFiniteError);
    CHECK_THROWS_AS(detail::check_finite_step({}, nan_value(), 7, name), NonFiniteError);
}
