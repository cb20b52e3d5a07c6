// VecEnv: masks and non-finite values named by copy and step, auto reset, threaded stepping.
#include <doctest/doctest.h>

#include <cmath>
#include <span>
#include <stdexcept>

#include "cartpole.hpp"
#include "maskrl/mask.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/vec_env.hpp"

using namespace maskrl;

namespace {
// An environment whose mask becomes empty at step 3.
struct BrokenMaskEnv {
    static constexpr int observation_size = 1;
    static constexpr int action_count = 2;
    int t = 0;
    void reset(std::uint64_t, std::span<float> obs) {
        t = 0;
        obs[0] = 0;
    }
    StepResult step(int, std::span<float> obs) {
        obs[0] = static_cast<float>(++t);
        return {};
    }
    Mask<2> action_mask() const { return t == 3 ? Mask<2>::none() : Mask<2>::all(); }
};
struct NanEnv : BrokenMaskEnv {
    StepResult step(int a, std::span<float> obs) {
        BrokenMaskEnv::step(a, obs);
        obs[0] = t == 2 ? std::nanf("") : obs[0];
        return {};
    }
    Mask<2> action_mask() const { return Mask<2>::all(); }
};
// Ends its episode every second step.
struct EndsEverySecondStep : BrokenMaskEnv {
    StepResult step(int a, std::span<float> obs) {
        BrokenMaskEnv::step(a, obs);
        return {.terminated = t == 2};
    }
    Mask<2> action_mask() const { return Mask<2>::all(); }
};
// Declares two components but steps with one int: its second choice would be sampled and
// trained on, and never reach it.
struct OneIntStep {
    ActionSpace space = ActionSpace::multi_discrete({3, 4});
    int observation_size() const { return 1; }
    ActionSpace action_space() const { return space; }
    void reset(std::uint64_t, std::span<float> obs) { obs[0] = 0; }
    StepResult step(int, std::span<float> obs) {
        obs[0] = 1;
        return {.terminated = true};
    }
};
}  // namespace

TEST_CASE("vec env: a step(int) environment with a space of several components is refused") {
    static_assert(DynamicEnvironment<OneIntStep> && StepsWithOneChoice<OneIntStep>);
    CHECK_THROWS_WITH_AS(VecEnv<OneIntStep>(std::vector<OneIntStep>(2), 1),
                         doctest::Contains("its action space is MultiDiscrete([3, 4]), 2 choices "
                                           "a step, but its step(int, obs) takes one"),
                         std::invalid_argument);
    CHECK_THROWS_AS(Ppo<OneIntStep>(OneIntStep{}, {.n_envs = 2, .n_steps = 8, .batch_size = 8}, 1),
                    std::invalid_argument);
    OneIntStep one;  // one component: as before
    one.space = ActionSpace::discrete(3);
    CHECK_NOTHROW(VecEnv<OneIntStep>(std::vector<OneIntStep>(2, one), 1));
}

TEST_CASE("vec env: an all-masked state names the environment and the step") {
    VecEnv<BrokenMaskEnv> envs(std::vector<BrokenMaskEnv>(3), 1);
    envs.reset();
    const int actions[3] = {0, 0, 0};
    envs.step(actions);
    envs.step(actions);
    try {
        envs.step(actions);
        FAIL("no error for an empty mask");
    } catch (const AllMaskedError& e) {
        CHECK(e.env_index() == 0);
        CHECK(e.step() == 3);
        CHECK(std::string(e.what()).find("environment 0 at step 3") != std::string::npos);
    }
}

TEST_CASE("vec env: a NaN observation is refused with the environment and step") {
    VecEnv<NanEnv> envs(std::vector<NanEnv>(2), 1);
    envs.reset();
    const int actions[2] = {0, 1};
    envs.step(actions);
    CHECK_THROWS_WITH_AS(envs.step(actions),
                         doctest::Contains("non-finite observation (entry 0) at episode step 2"),
                         NonFiniteError);
}

TEST_CASE("vec env: environments without a mask allow everything, auto reset keeps the end") {
    VecEnv<testing::CartPole> envs(std::vector<testing::CartPole>(4), 9, 2);
    envs.reset();
    CHECK(envs.masks().all());
    std::vector<int> actions(4, 1);  // always push right: the pole falls within ~10 steps
    int ended = 0;
    for (int t = 0; t < 100; ++t) {
        envs.step(actions);
        for (int i = 0; i < 4; ++i)
            if (envs.terminated(i)) {
                ++ended;
                // the final observation is the failing state, the current one a fresh start
                CHECK(std::abs(envs.final_observations()(2, i)) > 0.2f);
                CHECK(std::abs(envs.observations()(2, i)) <= 0.05f);
            }
    }
    CHECK(ended > 4);
    const auto episodes = envs.take_finished_episodes();
    CHECK(static_cast<int>(episodes.size()) == ended);
    CHECK(envs.take_finished_episodes().empty());
    CHECK_THROWS_AS(envs.step(std::vector<int>(3, 0)), std::invalid_argument);
    CHECK_THROWS_AS(envs.step(std::vector<int>{0, 0, 5, 0}), std::invalid_argument);
}

TEST_CASE("vec env: threaded stepping gives the same trajectories as one thread") {
    auto run = [](int threads) {
        VecEnv<testing::CartPole> envs(std::vector<testing::CartPole>(5), 42, threads);
        envs.reset();
        Rng rng(3);
        std::vector<int> actions(5);
        Matrix trace(4, 0);
        for (int t = 0; t < 300; ++t) {
            for (auto& a : actions) a = static_cast<int>(rng.below(2));
            envs.step(actions);
        }
        return Matrix(envs.observations());
    };
    CHECK(run(1) == run(2));
}

TEST_CASE("ppo: a NaN observation stops training naming the update, environment and step") {
    PpoConfig config{.n_envs = 2, .n_steps = 4, .batch_size = 8};
    Ppo<NanEnv> trainer(NanEnv{}, config, 1);
    CHECK_THROWS_WITH_AS(trainer.iterate(),
                         doctest::Contains("PPO update 1 (collection): environment 0 returned a "
                                           "non-finite observation (entry 0) at episode step 2"),
                         NonFiniteError);
}

namespace {
// Writes one value past its observation at step 2 (-7, into the next copy's without the guard);
// every copy does, so which error a step reports says which copy's is rethrown.
struct OverrunEnv {
    static constexpr int observation_size = 3;
    static constexpr int action_count = 2;
    int t = 0;
    void reset(std::uint64_t, std::span<float> obs) {
        t = 0;
        std::fill(obs.begin(), obs.end(), 0.0f);
    }
    StepResult step(int, std::span<float> obs) {
        ++t;
        float* p = obs.data();
        for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(t);
        if (t == 2) p[3] = -7.0f;
        return {};
    }
};
}  // namespace

TEST_CASE("vec env: an observation written past its end is refused with the environment and step") {
    VecEnv<OverrunEnv> envs(std::vector<OverrunEnv>(3), 5);
    envs.reset();
    const std::vector<int> actions(3, 0);
    envs.step(actions);
    // all three overran; every copy stepped, and the error is the lowest copy's
    CHECK_THROWS_WITH_AS(envs.step(actions),
                         "environment 0 wrote past its 3-value observation in step() at episode "
                         "step 2",
                         std::out_of_range);
    // the next copies hold their own step's values: no overrun reached them
    for (int copy = 1; copy < 3; ++copy)
        for (int k = 0; k < 3; ++k) CHECK(envs.observations()(k, copy) == 2.0f);
}

namespace {
// 65 536 actions fixed at compile time, 3 of them allowed (a Mask of 1 024 words).
struct HugeDiscrete {
    static constexpr int observation_size = 2;
    static constexpr int action_count = 65536;
    int t = 0;
    void reset(std::uint64_t, std::span<float> obs) {
        t = 0;
        obs[0] = obs[1] = 0.0f;
    }
    StepResult step(int a, std::span<float> obs) {
        if (!action_mask().allowed(a)) throw std::logic_error("a forbidden action was taken");
        obs[0] = static_cast<float>(++t) / 10.0f;
        obs[1] = static_cast<float>(a) / action_count;
        return {.reward = a == 65535 ? 1.0f : 0.0f, .truncated = t >= 10};
    }
    Mask<action_count> action_mask() const { return Mask<action_count>::only({7, 40000, 65535}); }
};
}  // namespace

TEST_CASE("vec env: 65 536 compile-time actions train under a mask without one forbidden move") {
    Ppo<HugeDiscrete> trainer(HugeDiscrete{},
                              {.n_envs = 2, .n_steps = 16, .batch_size = 32, .n_epochs = 1,
                               .network = {{8}, {8}, Activation::tanh}},
                              3);
    static_assert(Mask<65536>::all().count() == 65536);
    IterationStats s;
    CHECK_NOTHROW(s = trainer.iterate());  // step() throws on a forbidden action
    CHECK(s.total_steps == 32);
    // the policy is a distribution over the three allowed actions only: entropy at most
    // log 3, and near it for the untrained policy
    CHECK(s.entropy <= doctest::Approx(std::log(3.0f)).epsilon(1e-4));
    CHECK(s.entropy > 1.0f);
}

TEST_CASE("vec env: step checks every action before any copy steps") {
    VecEnv<EndsEverySecondStep> envs(std::vector<EndsEverySecondStep>(2), 1);
    envs.reset();
    envs.step(std::vector<int>{0, 0});
    // copy 1's choice is out of range: copy 0, one step from the end of its episode, must not
    // step (its episode ended, was reset and was never reported, before)
    CHECK_THROWS_WITH_AS(envs.step(std::vector<int>{1, 9}),
                         "VecEnv::step: action 9 for environment 1 is outside [0, 2)",
                         std::invalid_argument);
    CHECK(envs.env(0).t == 1);
    CHECK(envs.take_finished_episodes().empty());
    envs.step(std::vector<int>{1, 0});
    CHECK(envs.take_finished_episodes().size() == 2);
}
