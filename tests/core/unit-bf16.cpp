// Precision::bf16: the conversions, the clear refusal where bf16 is not available, and, where
// it is (the oneDNN backend on a CPU with AVX-512 BF16 or AMX), products within bf16's error
// of float32, gradients close to float32's, the optimiser's bf16 copy, same seed same bits,
// and learning (CartPole) as in float32.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include "cartpole.hpp"
#include "maskrl/adam.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/precision.hpp"

using namespace maskrl;

namespace {
bool bf16_here() { return bf16_unavailable_reason().empty(); }

Matrix bf16_random_matrix(Eigen::Index rows, Eigen::Index cols, Rng& rng) {
    Matrix m(rows, cols);
    for (Eigen::Index j = 0; j < cols; ++j)
        for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = static_cast<float>(rng.normal());
    return m;
}
}  // namespace

TEST_CASE("bf16: conversion rounds to nearest even and keeps NaN and infinities") {
    CHECK(to_bf16(1.0f) == 0x3f80);
    CHECK(from_bf16(0x3f80) == 1.0f);
    // 1 + 2^-8 lies half way between 1 and 1 + 2^-7: ties go to the even mantissa (1)
    CHECK(to_bf16(1.0f + 0x1p-8f) == 0x3f80);
    // 1 + 3 * 2^-8 lies half way between 1 + 2^-7 and 1 + 2^-6: to the even one, 1 + 2^-6
    CHECK(to_bf16(1.0f + 3 * 0x1p-8f) == 0x3f82);
    CHECK(to_bf16(1.0f + 0x1p-8f + 0x1p-12f) == 0x3f81);  // above half: up
    CHECK(std::isnan(from_bf16(to_bf16(std::numeric_limits<float>::quiet_NaN()))));
    CHECK(from_bf16(to_bf16(std::numeric_limits<float>::infinity())) ==
          std::numeric_limits<float>::infinity());
    CHECK(from_bf16(to_bf16(-2.5f)) == -2.5f);  // exact in bf16
    // every value comes back within half a unit in the last place: bf16 keeps 8 significant
    // bits, so the relative error is at most u = 2^-8
    Rng rng(3);
    double worst = 0;
    for (int i = 0; i < 10000; ++i) {
        const float x = static_cast<float>(rng.normal()) * 100.0f;
        worst = std::max(worst, std::abs(double(from_bf16(to_bf16(x))) - x) / std::abs(x));
    }
    CHECK(worst <= 0x1p-8);
    CHECK(worst > 0x1p-10);  // and it does round
    CHECK(parse_precision("bf16") == Precision::bf16);
    CHECK(parse_precision("fp16") == std::nullopt);
}

TEST_CASE("bf16: dispatch keeps float32 for one column and for small products") {
    CHECK_FALSE(bf16_pays(1024, 512, 1));  // one column: bound by reading the weights
    CHECK_FALSE(bf16_pays(1024, 512, 8));
    CHECK_FALSE(bf16_pays(64, 64, 1024));   // [64, 64] layers, even at minibatch 1024
    CHECK_FALSE(bf16_pays(128, 128, 1024)); // the quick preset's [128, 128] at minibatch 1024
    CHECK_FALSE(bf16_pays(128, 48, 1024));
    CHECK_FALSE(bf16_pays(6, 256, 4096));   // an output layer
    CHECK(bf16_pays(1024, 48, 64));         // the paper's first layers
    CHECK(bf16_pays(512, 1024, 64));        // the paper's actor at minibatch 64
    CHECK(bf16_pays(256, 256, 64));
    CHECK(bf16_pays(256, 256, 1024));       // the tuned preset's [256, 256] at minibatch 1024
    Mlp net({48, 64, 64, 6}, Activation::tanh);
    CHECK_FALSE(net.layer_uses_bf16(1, 4096));  // float32 network: never
}

TEST_CASE("bf16: asked for where it is not available, the error says what is missing") {
    if (bf16_here()) {
        MESSAGE("skipped: bf16 is available here, so the refusal is not reachable");
        return;
    }
    const std::string why = bf16_unavailable_reason();
    CHECK(why.find("precision bf16: ") == 0);
    Mlp net({4, 8, 2}, Activation::tanh);
    CHECK_THROWS_WITH_AS(net.set_precision(Precision::bf16), why.c_str(), std::invalid_argument);
    CHECK(net.precision() == Precision::fp32);
    PpoConfig c;
    c.precision = Precision::bf16;
    CHECK_THROWS_WITH_AS(Ppo<testing::CartPole>(testing::CartPole{}, c, 1), why.c_str(),
                         std::invalid_argument);
}

TEST_CASE("bf16: a layer's products stay within bf16's rounding of float32") {
    if (!bf16_here()) {
        MESSAGE("skipped: " << bf16_unavailable_reason());
        return;
    }
    // One linear layer, 512 inputs to 1024 outputs, batch 64. Rounding both operands to bf16
    // (unit roundoff u = 2^-8) changes each product a w by at most (1 + u)^2 - 1 < 2^-7 of
    // |a w|, and float32 accumulation adds far less, so |z_bf16 - z_fp32| <= 2^-7 sum |a w|.
    // (Measured: 0.00075, about 2^-10.4, as rounding errors of random signs partly cancel.)
    Rng rng(5);
    Mlp fp32({512, 1024}, Activation::relu);
    fp32.init_orthogonal(rng, 1.0f, 1.0f);
    Mlp bf16 = fp32;
    bf16.set_precision(Precision::bf16);
    REQUIRE(bf16.layer_uses_bf16(0, 64));
    const Matrix x = bf16_random_matrix(512, 64, rng);
    MlpWorkspace ws32, ws16;
    const Matrix z32 = fp32.forward(x, ws32), z16 = bf16.forward(x, ws16);
    const Matrix bound = fp32.weight(0).cwiseAbs() * x.cwiseAbs();
    double worst = 0;
    for (Eigen::Index i = 0; i < z32.size(); ++i)
        worst = std::max(worst, std::abs(double(z16(i)) - z32(i)) / (bound(i) + 1e-30));
    MESSAGE("worst error / sum |a w|: " << worst << " (bound 2^-7 = " << 0x1p-7 << ")");
    CHECK(worst <= 0x1p-7);
    CHECK(worst > 0);  // the bf16 path did run
    // the gradients of the same layer, by the same argument on each product
    const Matrix d = bf16_random_matrix(1024, 64, rng);
    fp32.backward(d, ws32, GradientMode::overwrite);
    bf16.backward(d, ws16, GradientMode::overwrite);
    const Matrix gw32 = Eigen::Map<const Matrix>(fp32.gradients().data(), 1024, 512);
    const Matrix gw16 = Eigen::Map<const Matrix>(bf16.gradients().data(), 1024, 512);
    const Matrix gbound = d.cwiseAbs() * x.cwiseAbs().transpose();
    double gworst = 0;
    for (Eigen::Index i = 0; i < gw32.size(); ++i)
        gworst = std::max(gworst, std::abs(double(gw16(i)) - gw32(i)) / (gbound(i) + 1e-30));
    CHECK(gworst <= 0x1p-7);
    CHECK(bf16.gradient_squared_norm(ws16) ==
          doctest::Approx(fp32.gradient_squared_norm(ws32)).epsilon(0.01));
}

TEST_CASE("bf16: gradients through a deep network stay close to float32's") {
    if (!bf16_here()) {
        MESSAGE("skipped: " << bf16_unavailable_reason());
        return;
    }
    // The paper's critic shape, narrower: the products of the 512 and 256 layers run in bf16
    // (the 128 layer and the output layer stay float32, as the dispatch rule says). Each product's
    // relative error is below 2^-7 (above); through four layers forward and back the errors
    // add to a few times that, so the gradient must agree to 2^-5 (3 %) in norm and point the
    // same way (cosine above 0.999). (Measured: 0.0086 and 0.99996.)
    Rng rng(9);
    Mlp fp32({48, 512, 256, 128, 1}, Activation::relu);
    fp32.init_orthogonal(rng, std::sqrt(2.0f), 1.0f);
    Mlp bf16 = fp32;
    bf16.set_precision(Precision::bf16);
    const Matrix x = bf16_random_matrix(48, 256, rng);
    MlpWorkspace ws32, ws16;
    const Matrix y32 = fp32.forward(x, ws32);
    const Matrix y16 = bf16.forward(x, ws16);
    CHECK((y16 - y32).norm() <= 0x1p-5 * y32.norm());
    const Matrix d = Matrix::Ones(1, 256) / 256.0f;
    fp32.backward(d, ws32, GradientMode::overwrite);
    bf16.backward(d, ws16, GradientMode::overwrite);
    const Vector g32 = fp32.gradients();
    const Vector g16 = bf16.gradients();
    const double relative = (g16 - g32).norm() / g32.norm();
    const double cosine = g16.dot(g32) / (g16.norm() * g32.norm());
    MESSAGE("bf16 gradient: relative difference " << relative << ", cosine " << cosine);
    CHECK(relative <= 0x1p-5);
    CHECK(cosine >= 0.999);
    // accumulate mode adds the same gradient
    bf16.zero_gradients();
    bf16.backward(d, ws16, GradientMode::accumulate);
    bf16.backward(d, ws16, GradientMode::accumulate);
    CHECK((bf16.gradients() - 2 * g16).norm() <= 1e-5 * g16.norm());
}

TEST_CASE("bf16: the optimiser step writes the bf16 copy of what it wrote") {
    Rng rng(2);
    Vector p = bf16_random_matrix(70000, 1, rng);  // more than one optimiser chunk
    const Vector g = bf16_random_matrix(70000, 1, rng);
    AdamState state;
    state.reset(p.size());
    std::vector<std::uint16_t> copy(static_cast<std::size_t>(p.size()));
    adam_step(p, g, state, 1e-3f, AdamConfig{}, 0.5f, nullptr, copy);
    for (Eigen::Index i = 0; i < p.size(); ++i)
        REQUIRE(copy[static_cast<std::size_t>(i)] == to_bf16(p(i)));
    std::vector<std::uint16_t> short_copy(10);
    CHECK_THROWS_AS(adam_step(p, g, state, 1e-3f, AdamConfig{}, 1.0f, nullptr, short_copy),
                    std::invalid_argument);
}

TEST_CASE("bf16: same seed, same bits, and CartPole learns") {
    if (!bf16_here()) {
        MESSAGE("skipped: " << bf16_unavailable_reason());
        return;
    }
    // [256, 256] networks: the hidden product of each update (256 x 256 x 256) runs in bf16,
    // the first layer, the output layer and the 8-copy collection in float32.
    PpoConfig config{.n_envs = 8, .n_steps = 256, .batch_size = 256, .n_epochs = 10,
                     .gamma = 0.99f, .gae_lambda = 0.95f, .ent_coef = 0.0f,
                     .learning_rate = 1e-3f};
    config.network = {{256, 256}, {256, 256}, Activation::tanh};
    config.precision = Precision::bf16;
    const auto train = [&](int iterations, PpoConfig c) {
        Ppo<testing::CartPole> trainer(testing::CartPole{}, c, 7);
        for (int i = 0; i < iterations; ++i) trainer.iterate();
        return trainer.policy().actor().parameters();
    };
    const Vector a = train(2, config), b = train(2, config);
    CHECK(a == b);
    // the bf16 products are split into blocks fixed by their shapes, so a learner team of any
    // size computes the same bits
    PpoConfig threads = config;
    threads.learner_threads = 3;
    CHECK(train(2, threads) == a);
    PpoConfig fp32 = config;
    fp32.precision = Precision::fp32;
    CHECK(a != train(2, fp32));  // bf16 did change the arithmetic
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 7);
    REQUIRE(trainer.policy().actor().layer_uses_bf16(1, 256));
    double best = 0;
    std::vector<double> recent;
    while (trainer.total_steps() < 400'000) {
        for (auto& e : trainer.iterate().episodes) recent.push_back(e.episode_return);
        if (recent.size() > 20) recent.erase(recent.begin(), recent.end() - 20);
        if (recent.size() == 20) {
            best = std::max(best, std::accumulate(recent.begin(), recent.end(), 0.0) / 20);
            if (best >= 450) break;
        }
    }
    MESSAGE("CartPole in bf16: best mean return over 20 episodes " << best << " after "
                                                                   << trainer.total_steps()
                                                                   << " steps");
    CHECK(best >= 450);
}
