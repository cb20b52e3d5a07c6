// maskrl::evaluate (with and without the mask, invalid actions counted) and the one-observation
// inference calls of ActorCritic.
#include <doctest/doctest.h>

#include <array>
#include <span>
#include <stdexcept>
#include <vector>

#include "maskrl/envs/lava_grid.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/policy.hpp"
#include "random_data.hpp"

using namespace maskrl;
using envs::LavaGrid;

namespace {

ActorCritic untrained_policy(std::uint64_t seed) {
    ActorCritic p(LavaGrid::observation_size, LavaGrid::action_count, {});
    Rng rng(seed);
    p.init(rng);
    return p;
}

}  // namespace

TEST_CASE("evaluate: under the mask no forbidden action is taken, without it they are counted") {
    const ActorCritic policy = untrained_policy(3);
    EvaluateOptions o{.episodes = 20, .seed = 9, .deterministic = false};
    const EvaluationResult masked = evaluate(policy, LavaGrid(true), o);
    REQUIRE(masked.returns.size() == 20);
    CHECK(masked.invalid_actions == 0);
    // the mask keeps the agent off lava: every episode reaches the goal or runs out of time
    for (std::size_t k = 0; k < masked.returns.size(); ++k)
        CHECK((masked.successes[k] == 1 || masked.lengths[k] == LavaGrid::step_limit));
    o.use_mask = false;
    const EvaluationResult unmasked = evaluate(policy, LavaGrid(true), o);
    // from the start only "down" is allowed, so a near-uniform policy picks a forbidden
    // action at the first step of most episodes
    CHECK(unmasked.invalid_actions >= 10);
    CHECK(unmasked.mean_return() < masked.mean_return());
    long long steps = 0;
    for (long long l : unmasked.lengths) steps += l;
    CHECK(unmasked.steps == steps);
}

TEST_CASE("evaluate: the same seed gives the same episodes, a policy of another shape is refused") {
    const ActorCritic policy = untrained_policy(4);
    const EvaluateOptions o{.episodes = 5, .seed = 1, .deterministic = false};
    const EvaluationResult a = evaluate(policy, LavaGrid(true), o);
    const EvaluationResult b = evaluate(policy, LavaGrid(true), o);
    CHECK(a.returns == b.returns);
    CHECK(a.lengths == b.lengths);
    const ActorCritic wrong(LavaGrid::observation_size, 3, {});
    CHECK_THROWS_AS(evaluate(wrong, LavaGrid(true), o), std::invalid_argument);
    const EvaluationResult capped =
        evaluate(policy, LavaGrid(true), {.episodes = 2, .max_episode_steps = 3});
    CHECK(capped.lengths == std::vector<long long>{3, 3});
    CHECK(capped.cut == std::vector<char>{1, 1});
}

TEST_CASE("inference: act_greedy is the batch argmax, needs no Eigen type, and checks sizes") {
    const ActorCritic policy = untrained_policy(5);
    Rng rng(2);
    const Matrix obs = testing::random_matrix(LavaGrid::observation_size, 1, rng);
    MaskMatrix masks = MaskMatrix::Constant(LavaGrid::action_count, 1, true);
    masks(2, 0) = false;
    ActWorkspace ws;
    int batch_action = -1;
    policy.act(obs, masks, {}, true, {&batch_action, 1}, ws);
    std::vector<float> observation(obs.data(), obs.data() + obs.size());
    const std::array<bool, 4> mask{true, true, false, true};
    CHECK(policy.act_greedy(observation, mask) == batch_action);
    CHECK(policy.act_greedy(observation, Mask<4>::only({0, 1, 3})) == batch_action);
    CHECK(policy.act_greedy(observation, Mask<4>::only({2})) == 2);  // the only allowed one
    Rng a(7), b(7);
    CHECK(policy.act_sampled(observation, Mask<4>::only({1, 3}), a) ==
          policy.act_sampled(observation, Mask<4>::only({1, 3}), b));
    const std::array<bool, 3> short_mask{true, true, true};
    CHECK_THROWS_AS((void)policy.act_greedy(observation, short_mask), std::invalid_argument);
    CHECK_THROWS_AS((void)policy.act_greedy(observation, Mask<4>::none()), AllMaskedError);
}

TEST_CASE("inference: a batch of MultiDiscrete actions, one choice per component") {
    const ActionSpace space = ActionSpace::multi_discrete({3, 2});
    ActorCritic policy(4, space, {{8}, {8}, Activation::tanh});
    Rng rng(6);
    policy.init(rng);
    const Matrix obs = testing::random_matrix(4, 2, rng);
    MaskMatrix masks = MaskMatrix::Constant(5, 2, true);
    masks(0, 0) = masks(1, 0) = false;  // sample 0: component 0 can only be 2
    masks(4, 1) = false;                // sample 1: component 1 can only be 0
    ActWorkspace ws;
    std::vector<int> actions(4, -1);
    std::vector<Rng*> rngs{&rng, &rng};
    policy.act(obs, masks, rngs, false, actions, ws);
    CHECK(actions[0] == 2);
    CHECK(actions[3] == 0);
    CHECK((actions[1] >= 0 && actions[1] < 2 && actions[2] >= 0 && actions[2] < 3));
    std::vector<int> too_few(2);
    CHECK_THROWS_AS(policy.act(obs, masks, rngs, false, too_few, ws), std::invalid_argument);
}

TEST_CASE("a default-constructed policy is refused by name, not read past its empty networks") {
    const ActorCritic none;
    CHECK(none.observation_size() == 0);
    const std::vector<float> obs(static_cast<std::size_t>(LavaGrid::observation_size), 0.0f);
    const std::array<bool, 4> mask = {true, true, true, true};
    CHECK_THROWS_WITH_AS((void)none.act_greedy(obs, mask),
                         doctest::Contains("default-constructed policy"), std::logic_error);
    CHECK_THROWS_WITH_AS((void)evaluate(none, LavaGrid(true), {.episodes = 1}),
                         doctest::Contains("default-constructed policy"), std::logic_error);
    ActorCritic batch;
    Rng rng(1);
    std::vector<int> actions;
    CHECK_THROWS_WITH_AS(batch.act(Matrix::Zero(2, 3), MaskMatrix::Constant(4, 3, true), rng,
                                   true, actions),
                         doctest::Contains("default-constructed policy"), std::logic_error);
}
