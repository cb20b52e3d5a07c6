// Observation normalisation (the study's running mean and variance clipped at +-10): the
// statistics against a direct computation, the clip, the bytes, and in PPO (the statistics
// follow what the policy saw, are saved in checkpoints, and are off and absent by default).
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>

#include "maskrl/evaluate.hpp"
#include "maskrl/observation_normalizer.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/training_state.hpp"

namespace {

using namespace maskrl;

/// Three observation values of very different scales (1000 + 50 u, 0.01 u, a constant 3),
/// u uniform in [0, 1); two actions, no mask, reward 1 for action 0.
struct Scaled {
    static constexpr int observation_size = 3, action_count = 2;
    Rng rng{0};
    int steps = 0;
    void reset(std::uint64_t seed, std::span<float> obs) {
        rng.seed(seed);
        steps = 0;
        write(obs);
    }
    StepResult step(int action, std::span<float> obs) {
        write(obs);
        return {.reward = action == 0 ? 1.0f : 0.0f, .truncated = ++steps >= 20};
    }
    void write(std::span<float> obs) {
        obs[0] = 1000.0f + 50.0f * static_cast<float>(rng.uniform());
        obs[1] = 0.01f * static_cast<float>(rng.uniform());
        obs[2] = 3.0f;
    }
};

Matrix random_batch(Rng& rng, int rows, int cols) {
    Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i)
        m(i) = static_cast<float>(5.0 + 3.0 * rng.normal());
    return m;
}

}  // namespace

TEST_CASE("observation normalizer: batches merge to the direct mean and variance") {
    Rng rng(2);
    const Matrix all = random_batch(rng, 4, 20);
    ObservationNormalizer whole(4, 10.0f), parts(4, 10.0f);
    whole.update(all);
    int at = 0;
    for (const int n : {3, 7, 1, 9}) {
        parts.update(all.middleCols(at, n));
        at += n;
    }
    CHECK(parts.count() == doctest::Approx(20.0001));
    for (int i = 0; i < 4; ++i) {
        CAPTURE(i);
        CHECK(parts.mean()(i) == doctest::Approx(whole.mean()(i)).epsilon(1e-12));
        CHECK(parts.variance()(i) == doctest::Approx(whole.variance()(i)).epsilon(1e-12));
        // against two passes in double; the prior (mean 0, variance 1, weight 1e-4) shifts the
        // result by about 1e-4 / 20 relative
        double mean = 0, var = 0;
        for (int j = 0; j < 20; ++j) mean += all(i, j) / 20.0;
        for (int j = 0; j < 20; ++j) var += (all(i, j) - mean) * (all(i, j) - mean) / 20.0;
        CHECK(parts.mean()(i) == doctest::Approx(mean).epsilon(1e-4));
        CHECK(parts.variance()(i) == doctest::Approx(var).epsilon(1e-4));
    }
}

TEST_CASE("observation normalizer: (x - mean) / sqrt(var + 1e-8), clipped") {
    ObservationNormalizer n(2, 1.5f);
    Matrix batch(2, 4);
    batch << 0, 2, 0, 2,  //
        7, 7, 7, 7;
    n.update(batch);
    const double mean0 = n.mean()(0), sd0 = std::sqrt(n.variance()(0) + 1e-8);
    Matrix in(2, 3), out;
    in << 2, 0, 100,  //
        7, 8, -5;
    n.normalize(in, out);
    CHECK(out(0, 0) == doctest::Approx((2 - mean0) / sd0));
    CHECK(out(0, 1) == doctest::Approx((0 - mean0) / sd0));
    CHECK(out(0, 2) == 1.5f);   // clipped
    // a constant: only the prior (variance 1, weight 1e-4) keeps its variance above 0
    const double mean1 = n.mean()(1), sd1 = std::sqrt(n.variance()(1) + 1e-8);
    CHECK(sd1 == doctest::Approx(std::sqrt((1e-4 + 49 * 1e-4 * 4 / 4.0001) / 4.0001)));
    CHECK(out(1, 0) == doctest::Approx((7 - mean1) / sd1));
    CHECK(out(1, 1) == 1.5f);
    CHECK(out(1, 2) == -1.5f);
    CHECK_THROWS_AS(n.normalize(Matrix::Zero(3, 1), out), std::invalid_argument);
    CHECK_THROWS_AS(ObservationNormalizer(2, 0.0f), std::invalid_argument);
}

TEST_CASE("observation normalizer: a NaN or infinite value is refused, the statistics kept") {
    Rng rng(5);
    ObservationNormalizer n(3, 10.0f);
    n.update(random_batch(rng, 3, 4));
    const std::string before = n.encode();
    for (const float bad : {std::nanf(""), INFINITY, -INFINITY}) {
        Matrix batch = random_batch(rng, 3, 2);
        batch(1, 1) = bad;
        CHECK_THROWS_WITH_AS(n.update(batch), doctest::Contains("a NaN or infinite observation"),
                             NonFiniteError);
        CHECK(n.encode() == before);
        Matrix out;
        CHECK_THROWS_WITH_AS(n.normalize(batch, out),
                             doctest::Contains("a NaN or infinite observation"), NonFiniteError);
    }
}

TEST_CASE("observation normalizer: bytes read back exactly, wrong bytes are refused by name") {
    Rng rng(4);
    ObservationNormalizer n(3, 10.0f);
    n.update(random_batch(rng, 3, 11));
    const std::string bytes = n.encode();
    const ObservationNormalizer back = ObservationNormalizer::decode(bytes, 3, "f");
    CHECK(back.encode() == bytes);
    CHECK(back.clip() == 10.0f);
    CHECK_THROWS_WITH_AS(ObservationNormalizer::decode(bytes, 4, "f"),
                         doctest::Contains("f: 72 bytes, expected 88 for 4-value observations"),
                         std::invalid_argument);
    std::string negative = bytes;
    const double minus = -1.0;
    std::memcpy(negative.data() + 8 * 6, &minus, 8);  // the first variance
    CHECK_THROWS_WITH_AS(ObservationNormalizer::decode(negative, 3, "f"),
                         doctest::Contains("negative or non-finite variance"),
                         std::invalid_argument);
}

TEST_CASE("observation normalizer: PPO takes in every observation it acts on, and saves them") {
    PpoConfig c{.n_envs = 2, .n_steps = 50, .batch_size = 50, .n_epochs = 1,
                .network = {{8}, {8}, Activation::tanh}};
    {
        Ppo<Scaled> off(Scaled{}, c, 1);
        off.iterate();
        CHECK(off.observation_normalizer().size() == 0);
    }
    c.normalize_observations = true;
    Ppo<Scaled> trainer(Scaled{}, c, 1);
    trainer.iterate();
    const ObservationNormalizer& n = trainer.observation_normalizer();
    REQUIRE(n.size() == 3);
    CHECK(n.count() == doctest::Approx(100.0001));  // 2 copies x 50 steps
    CHECK(n.mean()(0) == doctest::Approx(1025).epsilon(0.01));
    CHECK(n.variance()(0) == doctest::Approx(50.0 * 50 / 12).epsilon(0.3));
    CHECK(n.mean()(1) == doctest::Approx(0.005).epsilon(0.2));
    CHECK(n.mean()(2) == doctest::Approx(3.0).epsilon(1e-4));
    // same seed, same statistics and parameters
    Ppo<Scaled> again(Scaled{}, c, 1);
    again.iterate();
    CHECK(again.observation_normalizer().encode() == n.encode());
    CHECK(again.policy().actor().parameters() == trainer.policy().actor().parameters());
    // the checkpoint holds them; a file without them is refused by name
    CheckpointSections sections;
    store_training(sections, trainer);
    REQUIRE(sections.count("observation_normalizer") == 1);
    Ppo<Scaled> restored(Scaled{}, c, 9);
    restore_training(sections, "run.mrl", restored);
    CHECK(restored.observation_normalizer().encode() == n.encode());
    sections.erase("observation_normalizer");
    Ppo<Scaled> refused(Scaled{}, c, 9);
    CHECK_THROWS_WITH_AS(restore_training(sections, "run.mrl", refused),
                         "run.mrl: missing section 'observation_normalizer'", CheckpointError);
    // evaluate applies them, and refuses statistics of another size
    const ObservationNormalizer wrong(4, 10.0f);
    CHECK_THROWS_WITH_AS(evaluate(trainer.policy(), Scaled{},
                                  {.episodes = 1, .observation_normalizer = &wrong}),
                         doctest::Contains("the observation statistics are of 4 values"),
                         std::invalid_argument);
    CHECK(evaluate(trainer.policy(), Scaled{}, {.episodes = 1, .observation_normalizer = &n})
              .lengths.size() == 1);
}
