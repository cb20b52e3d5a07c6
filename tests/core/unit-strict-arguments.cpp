// Arguments of the public building blocks that used to be read or written past their ends, or
// accepted and turned into a wrong result: each is now refused by name (or, for nested
// inference, given buffers of its own). The memory errors showed under AddressSanitizer
// (.ci/run runs these cases under it).
#include <doctest/doctest.h>

#include <cstdint>
#include <span>
#include <stdexcept>
#include <vector>

#include "maskrl/adam.hpp"
#include "maskrl/distribution.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/gru.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/policy.hpp"
#include "maskrl/ppo_config.hpp"
#include "maskrl/ppo_update.hpp"
#include "maskrl/random.hpp"
#include "maskrl/recurrent_policy.hpp"

using namespace maskrl;

namespace {

// Two units, of which only unit 0 may act; unit 0 has two orders, unit 1 none. Without the
// mask a policy may pick unit 1, and then no order is allowed: that action is invalid.
struct IdleUnit {
    int steps = 0;
    int observation_size() const { return 2; }
    ActionSpace action_space() const { return ActionSpace::multi_discrete({2, 2}); }
    void reset(std::uint64_t, std::span<float> obs) {
        steps = 0;
        obs[0] = 1.0f;
        obs[1] = 0.0f;
    }
    StepResult step(std::span<const int> order, std::span<float> obs) {
        ++steps;
        obs[1] = static_cast<float>(steps);
        return {.reward = order[0] == 0 ? 1.0f : 0.0f,
                .truncated = steps >= 4,
                .invalid_actions = order[0] != 0 ? 1 : 0};
    }
    void action_mask(std::span<const int> chosen, int component, std::span<bool> mask) const {
        if (component == 0)
            mask[1] = false;
        else if (chosen[0] == 1)
            mask[0] = mask[1] = false;
    }
};

}  // namespace

TEST_CASE("strict arguments: Gru::backward checks the input against the forward pass") {
    Rng rng(3);
    Gru gru(4, 8);
    gru.init_orthogonal(rng);
    GruWorkspace ws;
    const std::vector<std::uint8_t> starts(6, 0);
    const Matrix input = Matrix::Random(4, 6), h0 = Matrix::Zero(8, 2);
    // no forward pass on the workspace yet: nothing to go back through (it divided by zero)
    CHECK_THROWS_WITH_AS(gru.backward(Matrix::Ones(8, 6), starts, input, ws, true),
                         "Gru::backward: the workspace holds no forward pass",
                         std::invalid_argument);
    gru.forward(input, starts, h0, ws);
    // an input of 40 rows where the forward pass had 4 (it was read past its end)
    CHECK_THROWS_WITH_AS(gru.backward(Matrix::Ones(8, 6), starts, Matrix::Random(40, 6), ws, true),
                         doctest::Contains("input 40x6 and 6 starts; the forward pass was 8x6, "
                                           "4x6 and 6"),
                         std::invalid_argument);
    CHECK_NOTHROW(gru.backward(Matrix::Ones(8, 6), starts, input, ws, true));
}

TEST_CASE("strict arguments: adam_step refuses moments or gradients of another size") {
    Vector parameters = Vector::Zero(1000), gradients = Vector::Ones(1000);
    AdamState never_reset;
    CHECK_THROWS_WITH_AS(adam_step(parameters, gradients, never_reset, 1e-3f, {}),
                         doctest::Contains("1000 parameters, 1000 gradients and moments of 0 and "
                                           "0 values"),
                         std::invalid_argument);
    AdamState state;
    state.reset(1000);
    const Vector shorter = Vector::Ones(999);
    CHECK_THROWS_AS(adam_step(parameters, shorter, state, 1e-3f, {}), std::invalid_argument);
    CHECK(parameters.isZero());  // nothing was applied
    CHECK(state.steps == 0);
    adam_step(parameters, gradients, state, 1e-3f, {});
    CHECK(state.steps == 1);
    CHECK(parameters(0) < 0.0f);
}

TEST_CASE("strict arguments: the masked distribution refuses components of no choices") {
    MaskedCategorical dist;
    const Matrix logits = Matrix::Zero(5, 2);
    const MaskMatrix open = MaskMatrix::Constant(5, 2, true);
    const std::vector<int> negative = {6, -1};  // sums to the 5 rows, and ran past them
    CHECK_THROWS_WITH_AS(dist.compute(logits, open, negative),
                         "MaskedCategorical: component 1 has -1 choices, expected >= 1",
                         std::invalid_argument);
    const std::vector<int> empty_first = {0, 5};
    CHECK_THROWS_AS(dist.compute(logits, open, empty_first), std::invalid_argument);
    const std::vector<int> two = {2, 3};
    dist.prepare(logits, open, two);
    CHECK_THROWS_WITH_AS(dist.compute_component(logits, open, 2),
                         "MaskedCategorical::compute_component: component 2, expected 0 to 1",
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(dist.compute_component(Matrix::Zero(5, 3), MaskMatrix::Constant(5, 3, true),
                                                0),
                         doctest::Contains("logits 5x3 and mask 5x3; prepare() was given 5x2"),
                         std::invalid_argument);
    dist.compute_component(logits, open, 1);
    CHECK(dist.probs()(2, 0) == doctest::Approx(1.0 / 3));
}

TEST_CASE("strict arguments: ppo_loss refuses per-sample inputs of another length") {
    MaskedCategorical dist;
    dist.compute(Matrix::Zero(3, 4), MaskMatrix::Constant(3, 4, true));
    const Matrix values = Matrix::Zero(1, 4);
    const std::vector<int> taken = {0, 1, 2};  // 3 choices for 4 samples
    const Vector four = Vector::Zero(4);
    Matrix d_logits(3, 4), d_values(1, 4);
    Vector scratch(3);
    const PpoConfig config;
    CHECK_THROWS_WITH_AS(ppo_loss(dist, values, taken, four, Matrix(), four, four, four, config,
                                  d_logits, d_values, scratch),
                         doctest::Contains("ppo_loss: for 4 samples"), std::invalid_argument);
    const std::vector<int> all = {0, 1, 2, 0};
    Matrix small_gradient(3, 2);
    CHECK_THROWS_AS(ppo_loss(dist, values, all, four, Matrix(), four, four, four, config,
                             small_gradient, d_values, scratch),
                    std::invalid_argument);
    CHECK_NOTHROW(ppo_loss(dist, values, all, four, Matrix(), four, four, four, config, d_logits,
                           d_values, scratch));
}

TEST_CASE("strict arguments: an activation that is neither relu nor tanh is refused") {
    PpoConfig config;
    config.network.activation = static_cast<Activation>(2);
    // it computed tanh, and its agent could not be read back ("unknown activation 2")
    CHECK_THROWS_WITH_AS(config.validate(),
                         "PpoConfig.network.activation = 2 is out of range: expected 0 (relu) or "
                         "1 (tanh)",
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(Mlp({4, 8, 2}, static_cast<Activation>(2)),
                         "Mlp: activation 2, expected Activation::relu (0) or Activation::tanh (1)",
                         std::invalid_argument);
}

TEST_CASE("strict arguments: a recurrent network of negative GRU units is refused") {
    CHECK_THROWS_WITH_AS(RecurrentNet(10, -3, {16}, 4, Activation::tanh),
                         "RecurrentNet: 10 inputs and -3 GRU units, expected >= 1 inputs and >= 0 "
                         "units (0: no GRU)",
                         std::invalid_argument);
    const RecurrentNet plain(10, 0, {16}, 4, Activation::tanh);
    CHECK_FALSE(plain.recurrent());
}

TEST_CASE("strict arguments: Rng::set_state refuses the all-zero state") {
    Rng rng(5);
    const Rng::State good = rng.state();
    Rng::State zero = good;
    zero.words = {0, 0, 0, 0};  // every draw 0, and below() looped for ever
    CHECK_THROWS_AS(rng.set_state(zero), std::invalid_argument);
    CHECK(rng.state() == good);
}

TEST_CASE("strict arguments: evaluation without the mask counts an action whose later "
          "components nothing allows") {
    ActorCritic policy(2, ActionSpace::multi_discrete({2, 2}),
                       NetworkConfig{{8}, {8}, Activation::tanh});
    Rng rng(11);
    policy.init(rng);
    const IdleUnit env;
    // nearly uniform choices: unit 1 is drawn in about half of the 80 steps, and then its
    // orders' mask allows nothing; that is the policy's invalid action, not a broken mask
    const EvaluationResult unmasked =
        evaluate(policy, env, {.episodes = 20, .seed = 3, .deterministic = false,
                               .use_mask = false});
    CHECK(unmasked.invalid_actions >= 20);
    CHECK(unmasked.invalid_actions <= 60);
    const EvaluationResult masked =
        evaluate(policy, env, {.episodes = 20, .seed = 3, .deterministic = false});
    CHECK(masked.invalid_actions == 0);
    CHECK(masked.mean_return() == doctest::Approx(4.0));
    // a first component that allows nothing is the environment's fault, mask or not
    struct NoUnit : IdleUnit {
        void action_mask(std::span<const int>, int component, std::span<bool> mask) const {
            if (component == 0) mask[0] = mask[1] = false;
        }
    };
    CHECK_THROWS_AS(evaluate(policy, NoUnit{}, {.episodes = 1, .use_mask = false}),
                    AllMaskedError);
}

TEST_CASE("strict arguments: a mask that asks another policy for an action keeps its own "
          "buffers") {
    // the outer policy's conditional mask consults a helper policy of other sizes; both used
    // one buffer per thread, so the helper resized it under the outer call (a use after free)
    Rng rng(21);
    ActorCritic outer(3, ActionSpace::multi_discrete({2, 3}),
                      NetworkConfig{{16}, {8}, Activation::tanh, {}, 1.0f});
    outer.init(rng);
    ActorCritic helper(7, 5, NetworkConfig{{32}, {8}, Activation::relu, {}, 1.0f});
    helper.init(rng);
    const std::vector<float> observation = {0.3f, -0.2f, 0.9f};
    const std::vector<float> helper_observation = {1, 0, 2, 0, 3, 0, 4};
    const bool helper_open[5] = {true, true, true, true, true};
    const int helper_choice =
        helper.act_greedy(helper_observation, std::span<const bool>(helper_open, 5));
    const auto forbid = [](int choice, std::span<bool> mask) { mask[choice % 3] = false; };
    std::vector<int> nested(2), precomputed(2);
    outer.act_greedy(
        observation,
        [&](std::span<const int>, int c, std::span<bool> mask) {
            if (c == 1)
                forbid(helper.act_greedy(helper_observation,
                                         std::span<const bool>(helper_open, 5)),
                       mask);
        },
        std::span<int>(nested));
    outer.act_greedy(
        observation,
        [&](std::span<const int>, int c, std::span<bool> mask) {
            if (c == 1) forbid(helper_choice, mask);
        },
        std::span<int>(precomputed));
    CHECK(nested == precomputed);
    CHECK(nested[1] != helper_choice % 3);
}
