// sb3-contrib's tests/test_invalid_actions.py (read at commit e88df68, the gymnasium era),
// ported case by case with its settings and budgets, each quoted beside its case. The
// environments are its InvalidActionEnvDiscrete, ...MultiDiscrete and ...MultiBinary (run-time
// spaces with invalid actions masked, tests/core/invalid_action_env.hpp). Its "MlpPolicy" is
// maskrl's default NetworkConfig ([64, 64], tanh) and its MaskablePPO defaults are PpoConfig's
// (n_steps 2048, batch 64, 10 epochs, lr 3e-4, clip 0.2, GAE 0.95); its learn(n) runs whole
// rollouts until at least n steps (learn(3000) with n_steps 2048 is two rollouts, 4 096 steps);
// its evaluate_policy(reward_threshold=r) asserts mean reward > r, over 10 episodes unless
// n_eval_episodes says otherwise, deterministic, as maskrl::evaluate's defaults.
//
// Where sb3 asserts a threshold on one seed (test_identity, seed 32), one seed says little:
// the case with sb3's budget keeps its check, and a separately named case compares the
// 20-seed mean at one rollout (2 048 steps) with sb3-contrib's own, measured with
// sb3-contrib 2.4.0 (issue 32): 84.1 on 20 seeds.
#include <doctest/doctest.h>

#include <cmath>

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

// A model sb3 builds and never trains (MaskablePPO("MlpPolicy", env, seed=s)).
ActorCritic untrained(const InvalidActionEnv& env, std::uint64_t seed) {
    ActorCritic policy(env.observation_size(), env.action_space(), {});
    Rng rng(seed);
    policy.init(rng);
    return policy;
}

// test_identity's model after learn(steps), scored as sb3 scores it (20 episodes).
double identity_score(std::uint64_t seed, long long steps) {
    // InvalidActionEnvDiscrete(dim=70, n_invalid_actions=55);
    // MaskablePPO("MlpPolicy", env, gamma=0.4, seed=32, verbose=0)
    const InvalidActionEnv env(ActionSpace::discrete(70), 55);
    Ppo<InvalidActionEnv> model(env, {.gamma = 0.4f}, seed);
    learn(model, steps);
    return evaluate(model.policy(), env, {.episodes = 20, .seed = seed}).mean_return();
}

}  // namespace

TEST_CASE("sb3-contrib: test_identity, learn(3000) on seed 32, mean reward > 90") {
    // model.learn(3000);
    // evaluate_policy(model, env, n_eval_episodes=20, reward_threshold=90, warn=False)
    // Measured here: 93.3. Its docstring: a random model scores about 6.
    const InvalidActionEnv env(ActionSpace::discrete(70), 55);
    CHECK(evaluate(untrained(env, 1), env, {.episodes = 20, .deterministic = false})
              .mean_return() < 20);
    CHECK(identity_score(32, 3000) > 90);
}

TEST_CASE("sb3-contrib: test_identity at one rollout, the 20-seed mean beside sb3-contrib's") {
    // sb3's threshold (> 90) is tuned to one seed: at one rollout (2 048 steps) sb3-contrib
    // 2.4.0 passes it on 1 seed of 20 and this port on 3 (seeds 15, 19, 20). What is compared
    // instead is the 20-seed mean: sb3-contrib's 84.1, this port's 86.2 (seeds 1 to 20; per
    // seed 78.7 to 93.7, standard deviation 3.55). Two 20-seed means of equal quality differ
    // by about sqrt(2 * 3.55^2 / 20) = 1.1 (one standard error); the margin, 3.5, is three of
    // them, and far below what a broken mask costs (sb3's docstring: about 30 unmasked).
    double sum = 0.0;
    for (std::uint64_t seed = 1; seed <= 20; ++seed) sum += identity_score(seed, 2048);
    const double mean = sum / 20.0;
    CAPTURE(mean);
    CHECK(std::abs(mean - 84.1) <= 3.5);
}

TEST_CASE("sb3-contrib: test_bootstraping, a time limit of 30, learn(128)") {
    // env = gym.wrappers.TimeLimit(InvalidActionEnvDiscrete(dim=20, n_invalid_actions=10), 30)
    // MaskablePPO("MlpPolicy", env, n_steps=64, seed=8).learn(128)   (asserts nothing more)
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

TEST_CASE("sb3-contrib: test_supports_discrete_action_space, all but the correct action masked "
          "scores > 99") {
    // MaskablePPO("MlpPolicy", InvalidActionEnvDiscrete(dim=20, n_invalid_actions=10),
    //             n_steps=64, seed=8).learn(100); evaluate_policy(model, env, warn=False)
    // then dim=20, n_invalid_actions=19, an untrained model (seed=8): reward_threshold=99
    const InvalidActionEnv env(ActionSpace::discrete(20), 10);
    Ppo<InvalidActionEnv> model(env, {.n_steps = 64}, 8);
    learn(model, 100);
    // sb3-contrib's evaluate_policy runs 10 episodes; under the mask none takes a forbidden
    // action
    const EvaluationResult trained = evaluate(model.policy(), env);
    CHECK(trained.returns.size() == 10);
    CHECK(trained.invalid_actions == 0);
    const InvalidActionEnv only_good(ActionSpace::discrete(20), 19);
    CHECK(evaluate(untrained(only_good, 8), only_good).mean_return() > 99);
}

TEST_CASE("sb3-contrib: test_supports_multi_discrete_action_space, MultiDiscrete([2, 3]) "
          "scores > 99 with all but the correct choices masked") {
    // InvalidActionEnvMultiDiscrete(dims=[2, 3], n_invalid_actions=1), n_steps=64, seed=8,
    // learn(100); then n_invalid_actions=3, an untrained model (seed=8): reward_threshold=99
    const InvalidActionEnv env(ActionSpace::multi_discrete({2, 3}), 1);
    Ppo<InvalidActionEnv> model(env, {.n_steps = 64}, 8);
    learn(model, 100);
    CHECK(evaluate(model.policy(), env).invalid_actions == 0);
    const InvalidActionEnv only_good(ActionSpace::multi_discrete({2, 3}), 3);
    CHECK(evaluate(untrained(only_good, 8), only_good).mean_return() > 99);
}

TEST_CASE("sb3-contrib: test_supports_multi_binary_action_space, MultiBinary(3) scores > 99 "
          "with all but the correct choices masked") {
    // InvalidActionEnvMultiBinary(dims=3, n_invalid_actions=1), n_steps=64, seed=8,
    // learn(100); then n_invalid_actions=3, an untrained model (seed=8): reward_threshold=99
    const InvalidActionEnv env(ActionSpace::multi_binary(3), 1);
    Ppo<InvalidActionEnv> model(env, {.n_steps = 64}, 8);
    learn(model, 100);
    CHECK(evaluate(model.policy(), env).invalid_actions == 0);
    const InvalidActionEnv only_good(ActionSpace::multi_binary(3), 3);
    CHECK(evaluate(untrained(only_good, 8), only_good).mean_return() > 99);
}

TEST_CASE("sb3-contrib: test_masked_evaluation and test_disabling_masking, masked evaluation "
          "beats evaluation with masking disabled") {
    // InvalidActionEnvDiscrete(dim=20, n_invalid_actions=19), MaskablePPO(..., seed=8):
    // evaluate_policy(reward_threshold=99) passes, with use_masking=False it fails, and
    // masked_avg_rew > unmasked_avg_rew
    const InvalidActionEnv env(ActionSpace::discrete(20), 19);
    const ActorCritic policy = untrained(env, 8);
    const EvaluationResult masked = evaluate(policy, env);
    const EvaluationResult unmasked = evaluate(policy, env, {.use_mask = false});
    CHECK(masked.mean_return() > 99);
    CHECK_FALSE(unmasked.mean_return() > 99);
    CHECK(masked.mean_return() > unmasked.mean_return());
    CHECK(unmasked.invalid_actions > 0);
}

TEST_CASE("sb3-contrib: test_supports_multi_envs, two copies") {
    // make_vec_env(InvalidActionEnvDiscrete(dim=20, n_invalid_actions=10), n_envs=2);
    // MaskablePPO("MlpPolicy", env, n_steps=256, gamma=0.4, seed=32).learn(100)
    const InvalidActionEnv env(ActionSpace::discrete(20), 10);
    Ppo<InvalidActionEnv> model(env, {.n_envs = 2, .n_steps = 256, .gamma = 0.4f}, 32);
    learn(model, 100);
    CHECK(model.total_steps() == 512);
    CHECK(evaluate(model.policy(), env).invalid_actions == 0);
}
