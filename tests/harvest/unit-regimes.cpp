// Huang and Ontanon's four regimes as library settings, each shown to take effect: masking,
// naive masking (PpoConfig::naive_masking), an invalid-action penalty without a mask
// (PpoConfig::invalid_action_penalty with StepResult::invalid_actions), and masking removed
// at evaluation (EvaluateOptions::use_mask = false), with invalid actions per episode.
#include <doctest/doctest.h>

#include <cmath>
#include <span>
#include <stdexcept>
#include <string>

#include "maskrl/envs/harvest.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/recurrent_ppo.hpp"
#include "maskrl/training_state.hpp"

namespace {

using namespace maskrl;

/// Eight actions of which the mask allows one (a different one each step); taking another
/// is an error. With one allowed action the masked policy is certain whatever its logits.
struct OneAllowed {
    static constexpr int observation_size = 8, action_count = 8;
    int allowed = 0, steps = 0;
    void reset(std::uint64_t seed, std::span<float> obs) {
        allowed = static_cast<int>(seed % 8);
        steps = 0;
        write(obs);
    }
    StepResult step(int action, std::span<float> obs) {
        if (action != allowed) throw std::logic_error("OneAllowed: a masked action was taken");
        const float reward = allowed % 2 == 0 ? 1.0f : 0.0f;
        allowed = (allowed * 5 + 3) % 8;
        write(obs);
        return {.reward = reward, .truncated = ++steps >= 16};
    }
    Mask<8> action_mask() const { return Mask<8>::only({allowed}); }
    void write(std::span<float> obs) const {
        for (int i = 0; i < 8; ++i) obs[i] = i == allowed ? 1.0f : 0.0f;
    }
};

/// Two actions, no mask; action 1 is invalid (reported, nothing else happens), every reward 0.
struct ReportsInvalid {
    static constexpr int observation_size = 2, action_count = 2;
    int steps = 0;
    void reset(std::uint64_t, std::span<float> obs) {
        steps = 0;
        obs[0] = 1.0f;
        obs[1] = 0.0f;
    }
    StepResult step(int action, std::span<float>) {
        return {.reward = 0.0f, .truncated = ++steps >= 16, .invalid_actions = action == 1};
    }
};

/// Reports a count of -1, which no step can contain.
struct Negative {
    static constexpr int observation_size = 1, action_count = 2;
    void reset(std::uint64_t, std::span<float> obs) { obs[0] = 0; }
    StepResult step(int, std::span<float>) { return {.invalid_actions = -1}; }
};

PpoConfig small_config() {
    return {.n_envs = 2, .n_steps = 64, .batch_size = 64, .n_epochs = 2,
            .network = {{16}, {16}, Activation::tanh}};
}

}  // namespace

TEST_CASE("regimes: masking leaves a one-action policy alone, naive masking moves it") {
    // Masked, the only allowed action has log-probability 0 and entropy 0 whatever the logits:
    // the actor's gradient is exactly 0. Naive masking computes both from the unmasked
    // logits, so the same rollout moves the actor and shows the unmasked entropy.
    const auto train = [](bool naive) {
        PpoConfig c = small_config();
        c.ent_coef = 0.01f;
        c.naive_masking = naive;
        Ppo<OneAllowed> trainer(OneAllowed{}, c, 3);
        const Vector before = trainer.policy().actor().parameters();
        const IterationStats s = trainer.iterate();
        return std::pair(s, (trainer.policy().actor().parameters() - before).norm());
    };
    const auto [masked, masked_change] = train(false);
    const auto [naive, naive_change] = train(true);
    CHECK(masked_change == 0.0f);
    CHECK(masked.entropy == 0.0f);
    CHECK(naive_change > 1e-4f);
    // near-uniform initial logits: about log 8
    CHECK(naive.entropy == doctest::Approx(std::log(8.0)).epsilon(0.05));
    // the rollout recorded the unmasked log-probabilities too (the study's naive masking), so
    // the first epoch starts at ratio 1; had it recorded the masked ones (0), the ratio would
    // start near 1/8 and approx_kl near 1.2
    CHECK(naive.approx_kl < 0.05f);
    CHECK(naive.approx_kl >= 0.0f);
}

TEST_CASE("regimes: the invalid-action penalty is learnt from, and kept out of the returns") {
    const auto train = [](float penalty) {
        PpoConfig c = small_config();
        c.learning_rate = 3e-3f;
        c.invalid_action_penalty = penalty;
        Ppo<ReportsInvalid> trainer(ReportsInvalid{}, c, 11);
        long long invalid = 0, steps = 0;
        for (int i = 0; i < 30; ++i) {
            const IterationStats s = trainer.iterate();
            if (i < 25) continue;  // the last 5 iterations
            for (const EpisodeRecord& e : s.episodes) {
                CHECK(e.episode_return == 0.0);  // reported without the penalty
                invalid += e.invalid_actions;
                steps += e.length;
            }
        }
        return static_cast<double>(invalid) / static_cast<double>(steps);
    };
    // no reward at all: advantages are 0 and the policy stays near its initial 1/2
    const double none = train(0.0f), penalised = train(-1.0f);
    MESSAGE("invalid share without penalty ", none, ", with -1: ", penalised);
    CHECK(none == doctest::Approx(0.5).epsilon(0.2));
    CHECK(penalised < 0.1);
}

TEST_CASE("regimes: masking removed at evaluation samples the actions the mask forbids") {
    ActorCritic policy(OneAllowed::observation_size, OneAllowed::action_count,
                       {{16}, {16}, Activation::tanh});
    Rng rng(5);
    policy.init(rng);
    const EvaluationResult masked =
        evaluate(policy, OneAllowed{}, {.episodes = 4, .deterministic = false});
    CHECK(masked.invalid_actions == 0);
    CHECK(masked.invalid_actions_per_episode() == 0.0);
    // unmasked, OneAllowed throws on the first forbidden action: evaluate harvest instead,
    // where an invalid source cell is a counted no-op
    const envs::Harvest masked_env({.map_size = 4, .masked = true});
    ActorCritic harvest_policy(masked_env.observation_size(), masked_env.action_space(),
                               {{32}, {32}, Activation::tanh});
    harvest_policy.init(rng);
    const EvaluationResult with_mask = evaluate(harvest_policy, masked_env,
                                                {.episodes = 2, .deterministic = false});
    const EvaluationResult removed = evaluate(
        harvest_policy, masked_env, {.episodes = 2, .deterministic = false, .use_mask = false});
    CHECK(with_mask.reported_invalid == std::vector<long long>{0, 0});
    CHECK(with_mask.invalid_actions == 0);
    // 2 of 16 source cells are valid: most of 200 steps are invalid
    REQUIRE(removed.reported_invalid.size() == 2);
    CHECK(removed.reported_invalid_per_episode() > 100);
    CHECK(removed.invalid_actions >= removed.reported_invalid[0] + removed.reported_invalid[1]);
}

TEST_CASE("regimes: Ppo trains on harvest with and without the mask, invalid actions counted") {
    for (const bool masked : {true, false}) {
        CAPTURE(masked);
        PpoConfig c = small_config();
        c.n_envs = 1;
        c.n_steps = 400;
        Ppo<envs::Harvest> trainer(envs::Harvest({.map_size = 4, .masked = masked}), c, 2);
        const IterationStats s = trainer.iterate();
        REQUIRE(s.episodes.size() == 2);
        for (const EpisodeRecord& e : s.episodes) {
            CHECK(e.length == 200);
            CHECK(e.truncated);
            if (masked)
                CHECK(e.invalid_actions == 0);
            else
                CHECK(e.invalid_actions > 100);
        }
    }
}

TEST_CASE("regimes: the settings are checked, and files from before them read as off") {
    PpoConfig c;
    c.invalid_action_penalty = 0.5f;
    CHECK_THROWS_WITH_AS(c.validate(),
                         doctest::Contains("PpoConfig.invalid_action_penalty = 0.5 is out of "
                                           "range"),
                         std::invalid_argument);
    c.invalid_action_penalty = -0.1f;
    c.naive_masking = true;
    CHECK_NOTHROW(c.validate());
    const PpoConfig back = decode_ppo_config(encode_ppo_config(c), "test");
    CHECK(back.invalid_action_penalty == -0.1f);
    CHECK(back.naive_masking);
    // a file written before the two fields existed
    std::string old = encode_ppo_config(PpoConfig{});
    for (const char* name : {"invalid_action_penalty ", "naive_masking "}) {
        const auto at = old.find(name);
        REQUIRE(at != std::string::npos);
        old.erase(at, old.find('\n', at) - at + 1);
    }
    const PpoConfig older = decode_ppo_config(old, "test");
    CHECK(older.invalid_action_penalty == 0.0f);
    CHECK_FALSE(older.naive_masking);
    // any other field is still required
    const auto at = old.find("gamma ");
    old.erase(at, old.find('\n', at) - at + 1);
    CHECK_THROWS_WITH_AS(decode_ppo_config(old, "test"), doctest::Contains("missing field 'gamma'"),
                         CheckpointError);
}

TEST_CASE("regimes: a negative invalid-action count is refused by name") {
    VecEnv<Negative> envs({Negative{}}, 1);
    envs.reset();
    const int action = 0;
    CHECK_THROWS_WITH_AS(envs.step(std::span<const int>(&action, 1)),
                         "environment 0 reported -1 invalid actions at episode step 1, "
                         "expected >= 0",
                         std::invalid_argument);
}

TEST_CASE("regimes: per-component ratios update harvest's MultiDiscrete policy otherwise") {
    // the same collection (same seed), then updates that differ only in how the ratio is
    // clipped: the feed-forward and the recurrent trainer both take the setting
    PpoConfig c = small_config();
    c.n_envs = 1;
    c.n_steps = 256;
    c.batch_size = 128;
    c.n_epochs = 4;
    c.learning_rate = 3e-3f;  // far enough from the old policy that clipping happens
    const auto feed_forward = [&](bool per_component) {
        PpoConfig config = c;
        config.per_component_ratio = per_component;
        Ppo<envs::Harvest> trainer(envs::Harvest({.map_size = 4}), config, 3);
        const IterationStats s = trainer.iterate();
        CHECK(s.clip_fraction > 0.0f);
        CHECK(s.clip_fraction <= 1.0f);
        const Vector p = trainer.policy().actor().parameters();
        CHECK(p.allFinite());
        return p;
    };
    CHECK(feed_forward(true) != feed_forward(false));
    const auto recurrent = [&](bool per_component) {
        PpoConfig config = c;
        config.per_component_ratio = per_component;
        RecurrentPpo<envs::Harvest> trainer(envs::Harvest({.map_size = 4}), config,
                                            {.hidden = 8, .sequence_length = 16}, 3);
        trainer.iterate();
        return Vector(trainer.policy().actor().head().parameters());
    };
    CHECK(recurrent(true) != recurrent(false));
    // the memory estimate counts the per-component log-probabilities the setting keeps
    PpoConfig with = c;
    with.per_component_ratio = true;
    const ActionSpace space = ActionSpace::multi_discrete({16, 6, 4, 4, 4, 4, 7, 16});
    const TrainingMemory off = estimate_training_memory(432, space, c, 0);
    const TrainingMemory on = estimate_training_memory(432, space, with, 0);
    CHECK(on.rollout - off.rollout == doctest::Approx(256.0 * 8 * sizeof(float)));
    CHECK(on.workspaces > off.workspaces);
}

TEST_CASE("regimes: RecurrentPpo refuses naive masking by name") {
    PpoConfig c = small_config();
    c.naive_masking = true;
    CHECK_THROWS_WITH_AS(RecurrentPpo<OneAllowed>(OneAllowed{}, c, {}, 1),
                         doctest::Contains("naive_masking is not supported"),
                         std::invalid_argument);
}
