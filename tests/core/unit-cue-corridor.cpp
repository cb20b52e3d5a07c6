// CueCorridor (maskrl/envs/cue_corridor.hpp), the memory task of issue 17: its mechanics and
// masks, and that a policy without memory stays at chance on it.

#include <doctest/doctest.h>

#include <array>

#include "maskrl/envs/cue_corridor.hpp"
#include "maskrl/ppo.hpp"

using namespace maskrl;
using envs::CueCorridor;

TEST_CASE("cue corridor: the cue shows at the first step only, the masks follow the walls") {
    CueCorridor env(3);
    std::array<float, CueCorridor::observation_size> obs{};
    env.reset(7, obs);
    const int cue = env.cue();
    CHECK(obs[static_cast<std::size_t>(cue)] == 1.0f);
    CHECK(obs[static_cast<std::size_t>(1 - cue)] == 0.0f);
    for (int step = 0; step < 3; ++step) {
        const auto mask = env.action_mask();
        CHECK(mask.allowed(CueCorridor::forward));
        CHECK_FALSE(mask.allowed(CueCorridor::left));
        CHECK_FALSE(mask.allowed(CueCorridor::right));
        const StepResult r = env.step(CueCorridor::forward, obs);
        CHECK_FALSE(r.terminated);
        CHECK(r.reward == 0.0f);
        CHECK(obs[0] == 0.0f);  // the cue is gone
        CHECK(obs[1] == 0.0f);
    }
    CHECK(obs[2] == 1.0f);  // at the fork
    const auto mask = env.action_mask();
    CHECK_FALSE(mask.allowed(CueCorridor::forward));
    CHECK(mask.allowed(CueCorridor::left));
    CHECK(mask.allowed(CueCorridor::right));
    const StepResult r = env.step(cue, obs);
    CHECK(r.terminated);
    CHECK(r.reward == 1.0f);
    CHECK(env.success());
    // both cues occur
    int lefts = 0;
    for (std::uint64_t s = 0; s < 200; ++s) {
        env.reset(s, obs);
        lefts += env.cue() == CueCorridor::left;
    }
    CHECK(lefts > 70);
    CHECK(lefts < 130);
}

TEST_CASE("cue corridor: a policy without memory stays at chance") {
    // At the fork the observation is the same whatever the cue, so any memoryless policy turns
    // the right way half of the time: over 1 000 episodes the share lies within 0.5 +- 0.06
    // (binomial standard deviation 0.016) however long it trains.
    PpoConfig config{.n_envs = 8, .n_steps = 72, .batch_size = 144, .n_epochs = 4,
                     .ent_coef = 0.0f, .learning_rate = 1e-3f,
                     .network = {{32}, {32}, Activation::tanh}};
    Ppo<CueCorridor> trainer(CueCorridor(8), config, 3);
    int episodes = 0, successes = 0;
    while (episodes < 2000) {
        for (const auto& e : trainer.iterate().episodes) {
            if (++episodes > 1000) successes += e.success;  // the second thousand
        }
    }
    const double rate = successes / static_cast<double>(episodes - 1000);
    MESSAGE("memoryless PPO on the cue corridor: ", rate);
    CHECK(rate > 0.44);
    CHECK(rate < 0.56);
}
