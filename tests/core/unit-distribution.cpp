#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "maskrl/distribution.hpp"

using namespace maskrl;

TEST_CASE("masked categorical: hand-computed log-probabilities and entropy") {
    Matrix logits(4, 1);
    logits << 1.0f, 2.0f, 50.0f, 0.0f;
    MaskMatrix mask(4, 1);
    mask << true, true, false, true;  // the huge logit is masked
    MaskedCategorical d;
    d.compute(logits, mask);
    const double z = std::exp(1.0) + std::exp(2.0) + std::exp(0.0);
    CHECK(d.log_prob(0, 0) == doctest::Approx(1.0 - std::log(z)));
    CHECK(d.log_prob(0, 1) == doctest::Approx(2.0 - std::log(z)));
    CHECK(d.log_prob(0, 3) == doctest::Approx(0.0 - std::log(z)));
    CHECK(d.probs()(2, 0) == 0.0f);
    CHECK(std::isfinite(d.log_prob(0, 2)));
    CHECK(d.log_prob(0, 2) == masked_logit);
    double h = 0;
    for (double l : {1.0, 2.0, 0.0}) h -= std::exp(l) / z * (l - std::log(z));
    CHECK(d.entropy(0) == doctest::Approx(h));
    CHECK(d.argmax(0) == 1);
}

TEST_CASE("masked categorical: a single allowed action has probability 1 and entropy 0") {
    Matrix logits = Matrix::Random(5, 3);
    MaskMatrix mask = MaskMatrix::Constant(5, 3, false);
    mask(2, 0) = mask(4, 1) = mask(0, 2) = true;
    MaskedCategorical d;
    d.compute(logits, mask);
    Rng rng(1);
    CHECK(d.sample(0, rng) == 2);
    CHECK(d.sample(1, rng) == 4);
    CHECK(d.sample(2, rng) == 0);
    CHECK(d.entropy(1) == doctest::Approx(0.0));
    CHECK(d.probs()(4, 1) == doctest::Approx(1.0));
}

TEST_CASE("masked categorical never samples a masked action and matches its probabilities") {
    Matrix logits(5, 1);
    logits << 3.0f, -1.0f, 0.5f, 8.0f, 0.0f;
    MaskMatrix mask(5, 1);
    mask << true, true, true, false, true;
    MaskedCategorical d;
    d.compute(logits, mask);
    Rng rng(2024);
    const int draws = 200'000;
    int counts[5] = {};
    for (int i = 0; i < draws; ++i) ++counts[d.sample(0, rng)];
    CHECK(counts[3] == 0);
    for (int a : {0, 1, 2, 4}) {
        const double p = d.probs()(a, 0);
        // binomial standard error; 5 sigma keeps this fixed-seed check far from flaky
        const double sigma = std::sqrt(p * (1 - p) / draws);
        CHECK(std::abs(counts[a] / double(draws) - p) < 5 * sigma + 1e-9);
    }
}

TEST_CASE("masked categorical: every column must allow something, shapes must agree") {
    MaskedCategorical d;
    CHECK_THROWS_AS(d.compute(Matrix::Zero(3, 2), MaskMatrix::Constant(3, 2, false)),
                    std::invalid_argument);
    CHECK_THROWS_AS(d.compute(Matrix::Zero(3, 2), MaskMatrix::Constant(3, 1, true)),
                    std::invalid_argument);
}

TEST_CASE("masked categorical gradients match finite differences") {
    Rng rng(5);
    Matrix logits(5, 1);
    for (int a = 0; a < 5; ++a) logits(a, 0) = static_cast<float>(rng.normal());
    MaskMatrix mask(5, 1);
    mask << true, false, true, true, true;
    MaskedCategorical d;
    d.compute(logits, mask);
    Vector d_logp(5), d_h(5);
    d.d_log_prob_d_logits(0, 2, d_logp);
    d.d_entropy_d_logits(0, d_h);
    const float h = 1e-2f;
    for (int j = 0; j < 5; ++j) {
        Matrix up = logits, down = logits;
        up(j, 0) += h;
        down(j, 0) -= h;
        MaskedCategorical du, dd;
        du.compute(up, mask);
        dd.compute(down, mask);
        CHECK(d_logp(j) == doctest::Approx((du.log_prob(0, 2) - dd.log_prob(0, 2)) / (2 * h))
                               .epsilon(1e-2).scale(1.0));
        CHECK(d_h(j) ==
              doctest::Approx((du.entropy(0) - dd.entropy(0)) / (2 * h)).epsilon(1e-2).scale(1.0));
    }
    CHECK(d_logp(1) == 0.0f);  // masked logits get no gradient
    CHECK(d_h(1) == 0.0f);
}

TEST_CASE("masked categorical: non-finite logits are reported as such, not as a masking error") {
    Matrix logits(3, 1);
    logits << 0.0f, std::nanf(""), 1.0f;
    MaskMatrix mask = MaskMatrix::Constant(3, 1, true);
    MaskedCategorical d;
    CHECK_THROWS_WITH_AS(d.compute(logits, mask), doctest::Contains("non-finite logit"),
                         NonFiniteError);
    mask(1, 0) = false;  // a NaN under a masked action does not matter
    CHECK_NOTHROW(d.compute(logits, mask));
    CHECK(d.probs()(1, 0) == 0.0f);
}

TEST_CASE("masked categorical by components: sums of log-probabilities and entropies, exact "
          "gradients") {
    // MultiDiscrete([3, 4, 2]) in double: one masked distribution per component.
    using Dist = BasicMaskedCategorical<double>;
    const std::vector<int> nvec{3, 4, 2};
    Rng rng(12);
    MatrixOf<double> logits(9, 2);
    for (Eigen::Index i = 0; i < logits.size(); ++i) logits(i) = rng.normal();
    MaskMatrix mask = MaskMatrix::Constant(9, 2, true);
    // rows 0-2 are component 0, 3-6 component 1, 7-8 component 2
    mask(1, 0) = mask(5, 0) = mask(7, 0) = false;  // one choice of each component masked
    mask(7, 1) = false;                             // component 2 of sample 1 has one choice
    Dist d;
    d.compute(logits, mask, nvec);
    REQUIRE(d.components() == 3);
    const std::vector<int> action{2, 1, 1};  // component-relative choices, all allowed
    for (Eigen::Index b = 0; b < 2; ++b) {
        double sum_log = 0, sum_entropy = 0;
        for (int c = 0, r0 = 0; c < 3; r0 += nvec[c], ++c) {
            Dist one;  // the component alone
            one.compute(logits.block(r0, b, nvec[c], 1), mask.block(r0, b, nvec[c], 1));
            sum_log += one.log_prob(0, action[c]);
            sum_entropy += one.entropy(0);
        }
        CHECK(d.log_prob(b, action) == doctest::Approx(sum_log).epsilon(1e-12));
        CHECK(d.entropy(b) == doctest::Approx(sum_entropy).epsilon(1e-12));
    }
    CHECK(d.probs().block(3, 1, 4, 1).sum() == doctest::Approx(1.0));
    CHECK(d.probs()(8, 1) == doctest::Approx(1.0));  // the only choice left
    // Finite differences of log p(action) and of the entropy against the named gradients.
    for (Eigen::Index b = 0; b < 2; ++b) {
        VectorOf<double> d_logp(9), d_h(9);
        d.d_log_prob_d_logits(b, action, d_logp);
        d.d_entropy_d_logits(b, d_h);
        for (Eigen::Index j = 0; j < 9; ++j) {
            const double step = 1e-6;
            MatrixOf<double> up = logits, down = logits;
            up(j, b) += step;
            down(j, b) -= step;
            Dist du, dd;
            du.compute(up, mask, nvec);
            dd.compute(down, mask, nvec);
            CHECK(d_logp(j) == doctest::Approx((du.log_prob(b, action) - dd.log_prob(b, action)) /
                                               (2 * step))
                                   .epsilon(1e-6));
            CHECK(d_h(j) == doctest::Approx((du.entropy(b) - dd.entropy(b)) / (2 * step))
                                .epsilon(1e-6));
        }
    }
    Rng draws(5);
    std::vector<int> sampled(3);
    for (int k = 0; k < 1000; ++k) {
        d.sample(0, draws, sampled);
        CHECK(sampled[0] != 1);  // never a masked choice
        CHECK(sampled[1] != 2);
        CHECK(sampled[2] != 0);
    }
}
