// One strictness for training, evaluation and inference (the same checks, the same error types,
// whoever steps the environment), and inference for every action space: a conditional mask
// asked component by component, through a callback or the environment itself.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <span>
#include <stdexcept>
#include <vector>

#include "maskrl/envs/lava_grid.hpp"
#include "maskrl/envs/unit_commands.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/vec_env.hpp"

using namespace maskrl;
using envs::UnitCommands;
using envs::UnitMasking;

namespace {

// What FaultyEnv gets wrong, at its second step (or at reset for the observation faults that
// say so).
enum class Fault {
    none,
    nan_reward,
    infinite_reward,
    infinite_observation,
    nan_observation_at_reset,
    write_past_end,
    all_masked,
    negative_invalid_count
};

// Discrete(3), observations of 2 values; one fault.
struct FaultyEnv {
    Fault fault = Fault::none;
    int t = 0;

    int observation_size() const { return 2; }
    ActionSpace action_space() const { return ActionSpace::discrete(3); }
    void reset(std::uint64_t, std::span<float> obs) {
        t = 0;
        obs[0] = fault == Fault::nan_observation_at_reset ? std::nanf("") : 0.0f;
        obs[1] = 1.0f;
    }
    StepResult step(int, std::span<float> obs) {
        ++t;
        const bool now = t == 2;
        obs[0] = now && fault == Fault::infinite_observation
                     ? std::numeric_limits<float>::infinity()
                     : static_cast<float>(t);
        obs[1] = 0.5f;
        // one value past the end: where the caller's buffer ends, or its guard slot
        if (now && fault == Fault::write_past_end) obs.data()[obs.size()] = 7.0f;
        float reward = 1.0f;
        if (now && fault == Fault::nan_reward) reward = std::nanf("");
        if (now && fault == Fault::infinite_reward)
            reward = -std::numeric_limits<float>::infinity();
        return {.reward = reward,
                .truncated = t >= 5,
                .invalid_actions = now && fault == Fault::negative_invalid_count ? -1 : 0};
    }
    void action_mask(std::span<bool> mask) const {
        if (fault == Fault::all_masked && t == 1)
            for (bool& b : mask) b = false;
    }
};

ActorCritic untrained(int inputs, const ActionSpace& space, std::uint64_t seed) {
    ActorCritic policy(inputs, space, {});
    Rng rng(seed);
    policy.init(rng);
    return policy;
}

// Runs `run` and returns its exception's message, checking its type.
template <class Error, class Run>
std::string message_of(Run&& run) {
    try {
        run();
    } catch (const Error& e) {
        return e.what();
    }
    FAIL("no exception of the expected type");
    return {};
}

}  // namespace

TEST_CASE("strictness: evaluate raises what training raises, for each fault of an environment") {
    const ActorCritic policy = untrained(2, ActionSpace::discrete(3), 1);
    const auto evaluate_with = [&](Fault f) {
        (void)evaluate(policy, FaultyEnv{f}, {.episodes = 2});
    };
    const auto train_with = [&](Fault f) {
        VecEnv<FaultyEnv> envs(std::vector<FaultyEnv>(1, FaultyEnv{f}), 1);
        envs.reset();
        for (int k = 0; k < 4; ++k) envs.step(std::vector<int>{0});
    };
    for (const auto& [fault, what] :
         {std::pair{Fault::nan_reward, "non-finite reward at episode step 2"},
          std::pair{Fault::infinite_reward, "non-finite reward at episode step 2"},
          std::pair{Fault::infinite_observation,
                    "non-finite observation (entry 0) at episode step 2"},
          std::pair{Fault::nan_observation_at_reset,
                    "non-finite observation (entry 0) at episode step 0"}}) {
        CAPTURE(what);
        CHECK(message_of<NonFiniteError>([&] { evaluate_with(fault); }).find(what) !=
              std::string::npos);
        CHECK(message_of<NonFiniteError>([&] { train_with(fault); }).find(what) !=
              std::string::npos);
    }
    // before, evaluate let an environment write past its observation's end (a heap overflow)
    const std::string past = "wrote past its 2-value observation in step() at episode step 2";
    CHECK(message_of<std::out_of_range>([&] {
              evaluate_with(Fault::write_past_end);
          }).find("maskrl::evaluate: the environment (episode 0) " + past) != std::string::npos);
    CHECK(message_of<std::out_of_range>([&] {
              train_with(Fault::write_past_end);
          }).find("environment 0 " + past) != std::string::npos);
    // evaluation names the episode (its one environment is copy 0 for env_index())
    try {
        evaluate_with(Fault::all_masked);
        FAIL("evaluate acted under a mask that allows nothing");
    } catch (const AllMaskedError& e) {
        CHECK(std::string(e.what()).find("every action is masked in evaluation episode 0 at "
                                         "step 1") != std::string::npos);
        CHECK(e.env_index() == 0);
        CHECK(e.step() == 1);
    }
    CHECK_THROWS_AS(train_with(Fault::all_masked), AllMaskedError);
    // before, evaluate summed a negative count of invalid actions that training refuses
    const std::string negative = "reported -1 invalid actions at episode step 2, expected >= 0";
    CHECK(message_of<std::invalid_argument>([&] {
              evaluate_with(Fault::negative_invalid_count);
          }).find("maskrl::evaluate: the environment (episode 0) " + negative) !=
          std::string::npos);
    CHECK(message_of<std::invalid_argument>([&] {
              train_with(Fault::negative_invalid_count);
          }).find("environment 0 " + negative) != std::string::npos);
    CHECK(evaluate(policy, FaultyEnv{}, {.episodes = 2}).mean_return() == 5.0);
}

TEST_CASE(
    "strictness: act_greedy and act_sampled refuse a non-finite observation and an empty "
    "mask with training's error types") {
    const ActorCritic policy = untrained(2, ActionSpace::multi_discrete({2, 3}), 2);
    Rng rng(3);
    std::vector<int> action(2);
    const MaskBuffer open(5);
    for (const float bad : {std::nanf(""), std::numeric_limits<float>::infinity()}) {
        const std::vector<float> observation{0.5f, bad};
        CHECK_THROWS_WITH_AS(policy.act_greedy(observation, open, action),
                             doctest::Contains("observation entry 1 is not finite"),
                             NonFiniteError);
        CHECK_THROWS_AS(policy.act_sampled(observation, open, rng, action), NonFiniteError);
    }
    const std::vector<float> observation{0.5f, 0.25f};
    MaskBuffer no_second(5);
    for (int j = 2; j < 5; ++j) no_second[static_cast<std::size_t>(j)] = false;
    CHECK_THROWS_WITH_AS(policy.act_greedy(observation, no_second, action),
                         doctest::Contains("every choice of component 1 is masked in the mask "
                                           "given to ActorCritic::act_greedy"),
                         AllMaskedError);
    CHECK_THROWS_AS(policy.act_sampled(observation, no_second, rng, action), AllMaskedError);
    // the conditional form: component 0 leaves nothing for component 1 when it chose 1
    const auto none_after_one = [](std::span<const int> chosen, int c, std::span<bool> m) {
        if (c == 1 && chosen[0] == 1)
            for (bool& b : m) b = false;
        if (c == 0) m[0] = false;
    };
    CHECK_THROWS_WITH_AS(policy.act_sampled(observation, none_after_one, rng, action),
                         doctest::Contains("component 1 is masked in the mask given to "
                                           "ActorCritic::act_sampled"),
                         AllMaskedError);
    // the environment's own mask, through act_greedy and act_sampled
    const ActorCritic discrete = untrained(2, ActionSpace::discrete(3), 4);
    FaultyEnv env{Fault::all_masked};
    env.t = 1;
    CHECK_THROWS_AS((void)discrete.act_greedy(observation, env), AllMaskedError);
    CHECK_THROWS_AS((void)discrete.act_sampled(observation, env, rng), AllMaskedError);
    env.t = 0;
    CHECK(discrete.act_greedy(observation, env) >= 0);
    // a policy for another space is refused by name
    CHECK_THROWS_WITH_AS(policy.act_greedy(observation, env, action),
                         doctest::Contains("acts in MultiDiscrete([2, 3]); the environment has 2 "
                                           "and Discrete(3)"),
                         std::invalid_argument);
}

TEST_CASE(
    "inference: a conditional mask, asked component by component, allows no invalid order "
    "in 10 000 decisions, where the product mask does") {
    using Conditional = UnitCommands<UnitMasking::conditional>;
    Ppo<Conditional> model(Conditional{},
                           {.n_envs = 8,
                            .n_steps = 128,
                            .batch_size = 256,
                            .n_epochs = 4,
                            .gamma = 0.5f,
                            .ent_coef = 0.01f,
                            .learning_rate = 1e-3f},
                           1);
    while (model.total_steps() < 4096) model.iterate();
    const ActorCritic& policy = model.policy();
    // each way of acting plays 10 000 orders; counts the illegal ones (reward -1)
    const auto illegal_orders = [&](auto&& act) {
        Conditional env;
        std::vector<float> obs(static_cast<std::size_t>(env.observation_size()));
        std::vector<int> order(2);
        env.reset(11, obs);
        int illegal = 0;
        for (int k = 0; k < 10'000; ++k) {
            act(env, obs, order);
            const StepResult r = env.step(order, obs);
            illegal += r.reward < 0;
            if (r.truncated) env.reset(12 + static_cast<std::uint64_t>(k), obs);
        }
        return illegal;
    };
    Rng rng(5);
    const auto callback_of = [](const Conditional& env) {
        return [&env](std::span<const int> chosen, int c, std::span<bool> m) {
            env.action_mask(chosen, c, m);
        };
    };
    CHECK(illegal_orders([&](const Conditional& env, std::span<const float> obs,
                             std::span<int> order) { policy.act_greedy(obs, env, order); }) == 0);
    CHECK(illegal_orders([&](const Conditional& env, std::span<const float> obs,
                             std::span<int> order) { policy.act_sampled(obs, env, rng, order); }) ==
          0);
    CHECK(illegal_orders(
              [&](const Conditional& env, std::span<const float> obs, std::span<int> order) {
                  policy.act_sampled(obs, callback_of(env), rng, order);
              }) == 0);
    // the same policy under the product mask (every unit, any command legal for some unit)
    const int product_illegal =
        illegal_orders([&](const Conditional&, std::span<const float> obs, std::span<int> order) {
            // read from the observation's legal-command table (units x commands, from entry 10)
            MaskBuffer mask(10);
            for (int c = 0; c < 6; ++c) {
                bool any = false;
                for (int u = 0; u < 4; ++u) any |= obs[10 + u * 6 + c] > 0.5f;
                mask[4 + static_cast<std::size_t>(c)] = any;
            }
            policy.act_sampled(obs, mask, rng, order);
        });
    CAPTURE(product_illegal);
    CHECK(product_illegal > 0);
}

TEST_CASE("inference: act_greedy with the environment is the callback's choice and evaluate's") {
    using Conditional = UnitCommands<UnitMasking::conditional>;
    const Conditional env0;
    const ActorCritic policy = untrained(env0.observation_size(), env0.action_space(), 6);
    Conditional env;
    std::vector<float> obs(static_cast<std::size_t>(env.observation_size()));
    env.reset(3, obs);
    for (int k = 0; k < 50; ++k) {
        std::vector<int> by_env(2), by_callback(2);
        policy.act_greedy(obs, env, by_env);
        policy.act_greedy(
            obs,
            [&](std::span<const int> chosen, int c, std::span<bool> m) {
                env.action_mask(chosen, c, m);
            },
            by_callback);
        REQUIRE(by_env == by_callback);
        env.step(by_env, obs);
    }
    // one evaluated episode's return is the greedy play's
    Conditional played;
    played.reset(Rng(0).split(), obs);
    double played_return = 0.0;
    for (int k = 0; k < Conditional::step_limit; ++k) {
        std::vector<int> order(2);
        policy.act_greedy(obs, played, order);
        played_return += played.step(order, obs).reward;
    }
    CHECK(evaluate(policy, env0, {.episodes = 1, .seed = 0}).returns[0] == played_return);
}

TEST_CASE("MaskBuffer: a run-time mask that is a span of bool") {
    MaskBuffer m(4);
    CHECK(m.size() == 4);
    m[2] = false;
    const std::span<const bool> view = m;
    CHECK(view.size() == 4);
    CHECK((view[0] && view[1] && !view[2] && view[3]));
    MaskBuffer copy = m;
    m.fill(false);
    CHECK((copy[0] && !copy[2]));
    CHECK_FALSE(m[0]);
}

TEST_CASE("inference: act_greedy with a compile-time environment reads its Mask") {
    using envs::LavaGrid;
    const ActorCritic policy = untrained(LavaGrid::observation_size,
                                         ActionSpace::discrete(LavaGrid::action_count), 7);
    LavaGrid env(true);
    std::vector<float> obs(LavaGrid::observation_size);
    env.reset(2, obs);
    Rng a(4), b(4);
    for (int k = 0; k < 20; ++k) {
        const int greedy = policy.act_greedy(obs, env);
        REQUIRE(greedy == policy.act_greedy(obs, env.action_mask()));
        REQUIRE(env.action_mask().allowed(greedy));
        REQUIRE(policy.act_sampled(obs, env, a) == policy.act_sampled(obs, env.action_mask(), b));
        const StepResult r = env.step(greedy, obs);
        if (r.terminated || r.truncated) env.reset(3 + static_cast<std::uint64_t>(k), obs);
    }
}
