// sb3-contrib's tests/test_invalid_actions.py, ported: the same environments (run-time
// Discrete, MultiDiscrete and MultiBinary spaces with invalid actions masked), settings and
// thresholds. sb3-contrib's MlpPolicy is maskrl's default NetworkConfig ([64, 64], tanh), and
// its evaluate_policy(deterministic=True) is maskrl::evaluate's default.
#include <doctest/doctest.h>

#include "invalid_action_env.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/ppo.hpp"

using namespace maskrl;
using testing::InvalidActionEnv;

namespace {

// sb3's learn(n): whole rollouts until at least n steps.
template <class E>
void learn(Ppo<E>& model, long long steps) {
    while (model.total_steps() < steps) model.iterate();
}

ActorCritic untrained(const InvalidActionEnv& env, std::uint64_t seed) {
    ActorCritic policy(env.observation_size(), env.action_space(), {});
    Rng rng(seed);
    policy.init(rng);
    return policy;
}

// test_identity's model (with the settings the issue names) after learn(3000).
double identity_score(std::uint64_t seed) {
    const InvalidActionEnv env(ActionSpace::discrete(70), 55);
    Ppo<InvalidActionEnv> model(
        env, {.n_steps = 2048, .n_epochs = 2, .gamma = 0.1f, .clip_range = 0.4f}, seed);
    learn(model, 3000);
    return evaluate(model.policy(), env, {.episodes = 20, .seed = seed}).mean_return();
}

}  // namespace

TEST_CASE("sb3-contrib: identity, Discrete(70) with 55 invalid actions, mean reward >= 90") {
    // a random policy scores about 100 / 15 (sb3's docstring: ~6)
    const InvalidActionEnv env(ActionSpace::discrete(70), 55);
    CHECK(evaluate(untrained(env, 1), env, {.episodes = 20, .deterministic = false})
              .mean_return() < 20);
    CHECK(identity_score(32) >= 90);
}

TEST_CASE("sb3-contrib: bootstrapping with a time limit") {
    const InvalidActionEnv env(ActionSpace::discrete(20), 10, 30);  // TimeLimit(env, 30)
    Ppo<InvalidActionEnv> model(env, {.n_steps = 64}, 8);
    bool truncations = false;
    while (model.total_steps() < 128)
        for (const EpisodeRecord& e : model.iterate().episodes) {
            CHECK(e.length == 30);
            truncations |= e.truncated;
        }
    CHECK(truncations);
}

TEST_CASE("sb3-contrib: Discrete space; all but the correct action masked scores >= 99") {
    const InvalidActionEnv env(ActionSpace::discrete(20), 10);
    Ppo<InvalidActionEnv> model(env, {.n_steps = 64}, 8);
    learn(model, 100);
    CHECK(evaluate(model.policy(), env).returns.size() == 10);
    const InvalidActionEnv only_good(ActionSpace::discrete(20), 19);
    CHECK(evaluate(untrained(only_good, 8), only_good).mean_return() >= 99);
}

TEST_CASE("sb3-contrib: MultiDiscrete([2, 3]); all but the correct choices masked scores >= 99") {
    const InvalidActionEnv env(ActionSpace::multi_discrete({2, 3}), 1);
    Ppo<InvalidActionEnv> model(env, {.n_steps = 64}, 8);
    learn(model, 100);
    CHECK(evaluate(model.policy(), env).invalid_actions == 0);
    const InvalidActionEnv only_good(ActionSpace::multi_discrete({2, 3}), 3);
    CHECK(evaluate(untrained(only_good, 8), only_good).mean_return() >= 99);
}

TEST_CASE("sb3-contrib: MultiBinary(3); all but the correct choices masked scores >= 99") {
    const InvalidActionEnv env(ActionSpace::multi_binary(3), 1);
    Ppo<InvalidActionEnv> model(env, {.n_steps = 64}, 8);
    learn(model, 100);
    CHECK(evaluate(model.policy(), env).invalid_actions == 0);
    const InvalidActionEnv only_good(ActionSpace::multi_binary(3), 3);
    CHECK(evaluate(untrained(only_good, 8), only_good).mean_return() >= 99);
}

TEST_CASE("sb3-contrib: masked evaluation beats evaluation with masking disabled") {
    const InvalidActionEnv env(ActionSpace::discrete(20), 19);
    const ActorCritic policy = untrained(env, 8);
    const EvaluationResult masked = evaluate(policy, env);
    const EvaluationResult unmasked = evaluate(policy, env, {.use_mask = false});
    CHECK(masked.mean_return() >= 99);
    CHECK(masked.mean_return() > unmasked.mean_return());
    CHECK(unmasked.invalid_actions > 0);
}

TEST_CASE("sb3-contrib: several environment copies") {
    const InvalidActionEnv env(ActionSpace::discrete(20), 10);
    Ppo<InvalidActionEnv> model(env, {.n_envs = 2, .n_steps = 256, .gamma = 0.4f}, 32);
    learn(model, 100);
    CHECK(model.total_steps() == 512);
    CHECK(evaluate(model.policy(), env).invalid_actions == 0);
}

TEST_CASE("sb3-contrib: identity passes on at least 18 of 20 training seeds") {
    // sb3-contrib checks one seed (32). Measured here: 20 of 20 pass (scores 90.0 to 99.4);
    // the margin of two allows for another compiler's rounding.
    int passed = 0;
    for (std::uint64_t seed = 1; seed <= 20; ++seed) passed += identity_score(seed) >= 90;
    CAPTURE(passed);
    CHECK(passed >= 18);
}
