// Benchmarks of PPO on the navigation task: one update (10 epochs over 2048 samples,
// minibatch 64) with and without the mask, at the paper's and at small network sizes, and one
// whole training iteration (collection + update) with the paper's and the quick settings.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <catch2/catch.hpp>
#include <maskrl/envs/nav/learner.hpp>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/maskrl.hpp>

#include "bench_threads.hpp"
#include "nav_configs.hpp"

#include <cstdio>
#include <string>

using namespace maskrl;
using namespace maskrl::envs::nav;

namespace {

void bench_update(const char* name, MaskKind mask, bool paper_networks) {
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = mask});
    Ppo<NavEnv> trainer(env, update_config(paper_networks), 3);
    trainer.collect_rollout();
    BENCHMARK(name) {
        IterationStats stats;
        trainer.update_policy(stats);
        return stats.policy_loss;
    };
}

}  // namespace

TEST_CASE("ppo/update/masked") { bench_update("ppo/update/masked", MaskKind::advanced, true); }
TEST_CASE("ppo/update/unmasked") { bench_update("ppo/update/unmasked", MaskKind::none, true); }
TEST_CASE("ppo/update/masked-small") {
    bench_update("ppo/update/masked-small", MaskKind::advanced, false);
}
TEST_CASE("ppo/update/unmasked-small") {
    bench_update("ppo/update/unmasked-small", MaskKind::none, false);
}

TEST_CASE("ppo/train/paper") {
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::advanced});
    PpoConfig c = maskrl::envs::nav::paper_learner(training_curriculum_steps);
    c.learner_threads = bench_threads();
    Ppo<NavEnv> trainer(env, c, 4);
    BENCHMARK("ppo/train/paper") { return trainer.iterate().total_steps; };
}

// The same iterations with bf16 products (oneDNN; skipped where bf16 is unavailable).
TEST_CASE("ppo/train/paper-bf16") {
    if (const std::string why = bf16_unavailable_reason(); !why.empty()) {
        WARN("skipped: " << why);
        return;
    }
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::advanced});
    PpoConfig c = maskrl::envs::nav::paper_learner(training_curriculum_steps);
    c.learner_threads = bench_threads();
    c.precision = Precision::bf16;
    Ppo<NavEnv> trainer(env, c, 4);
    BENCHMARK("ppo/train/paper-bf16") { return trainer.iterate().total_steps; };
}

TEST_CASE("ppo/train/small-bf16") {
    if (const std::string why = bf16_unavailable_reason(); !why.empty()) {
        WARN("skipped: " << why);
        return;
    }
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::advanced});
    PpoConfig c = update_config(false);
    c.precision = Precision::bf16;
    Ppo<NavEnv> trainer(env, c, 4);
    BENCHMARK("ppo/train/small-bf16") { return trainer.iterate().total_steps; };
}

TEST_CASE("ppo/train/paper-1thread") {
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::advanced});
    Ppo<NavEnv> trainer(env, maskrl::envs::nav::paper_learner(training_curriculum_steps), 4);
    BENCHMARK("ppo/train/paper-1thread") { return trainer.iterate().total_steps; };
}

TEST_CASE("ppo/train/small") {
    // the paper's settings (one environment, 2048 steps, minibatch 64, 10 epochs) with
    // [64, 64] networks, the setting of the comparison with sb3
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::advanced});
    Ppo<NavEnv> trainer(env, update_config(false), 4);
    BENCHMARK("ppo/train/small") { return trainer.iterate().total_steps; };
}

TEST_CASE("ppo/train/small-unmasked") {
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::none});
    Ppo<NavEnv> trainer(env, update_config(false), 4);
    BENCHMARK("ppo/train/small-unmasked") { return trainer.iterate().total_steps; };
}

TEST_CASE("ppo/train/quick") {
    Ppo<NavEnv> trainer(hardest_stage(),
                        quick_preset_config({{128, 128}, {128, 128}, Activation::tanh}), 5);
    BENCHMARK("ppo/train/quick") { return trainer.iterate().total_steps; };
}

namespace {

// Where one training iteration of the paper's settings spends its time: the trainer's own
// phase clocks summed over `iterations` iterations after one to warm up, printed to stderr as
// "breakdown <case> <part> <seconds per iteration>" lines (scripts/bench-report.py reads them).
void breakdown(const char* name, Precision precision) {
    NavEnv env({.difficulty = training_curriculum[5].difficulty, .mask = MaskKind::advanced});
    PpoConfig c = maskrl::envs::nav::paper_learner(training_curriculum_steps);
    c.learner_threads = bench_threads();
    c.precision = precision;
    Ppo<NavEnv> trainer(env, c, 4);
    trainer.iterate();
    constexpr int iterations = 4;
    double collect = 0, value_pass = 0, update = 0, products = 0, optimiser = 0;
    for (int i = 0; i < iterations; ++i) {
        const IterationStats s = trainer.iterate();
        collect += s.collect_seconds;
        value_pass += s.value_pass_seconds;
        update += s.update_seconds;
        products += s.products_seconds;
        optimiser += s.optimiser_seconds;
    }
    const double total = collect + update;
    const auto line = [&](const char* part, double seconds) {
        std::fprintf(stderr, "breakdown %s %s %.6f %.4f\n", name, part, seconds / iterations,
                     seconds / total);
    };
    line("collection-steps", collect - value_pass);
    line("collection-value-pass", value_pass);
    line("update-products", products);
    line("update-adam", optimiser);
    line("update-rest", update - products - optimiser);
    line("total", total);
    CHECK(products > 0);
    CHECK(optimiser > 0);
}

}  // namespace

TEST_CASE("ppo/breakdown/paper") { breakdown("ppo/breakdown/paper", Precision::fp32); }

TEST_CASE("ppo/breakdown/paper-bf16") {
    if (const std::string why = bf16_unavailable_reason(); !why.empty()) {
        WARN("skipped: " << why);
        return;
    }
    breakdown("ppo/breakdown/paper-bf16", Precision::bf16);
}
