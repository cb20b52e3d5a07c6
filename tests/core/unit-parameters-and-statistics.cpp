// What a trainer, a policy and a checkpoint take from outside is checked before it is used:
// parameters of another shape, an action space no policy can act in, observation statistics
// of another clip or size, and the statistics beside a stored policy.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>

#include "cartpole.hpp"
#include "invalid_action_env.hpp"
#include "maskrl/checkpoint.hpp"
#include "maskrl/envs/cue_corridor.hpp"
#include "maskrl/observation_normalizer.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/recurrent_ppo.hpp"
#include "maskrl/training_state.hpp"

using namespace maskrl;

namespace {
PpoConfig small_cartpole() {
    return {.n_envs = 2, .n_steps = 16, .batch_size = 16, .n_epochs = 1,
            .network = {{8}, {8}, Activation::tanh}};
}
}  // namespace

TEST_CASE("set_parameters: networks of another shape or another action space are refused") {
    Ppo<testing::CartPole> trainer(testing::CartPole{}, small_cartpole(), 1);
    const Vector before = trainer.policy().actor().parameters();
    // a smaller hidden layer: its parameters would be read through the trainer's offsets and
    // updated through Adam's moments of the other size (memory past the end, before the check)
    const ActorCritic narrow(4, 2, {{4}, {8}, Activation::tanh});
    CHECK_THROWS_WITH_AS(trainer.set_parameters(narrow),
                         "Ppo::set_parameters: the given actor is dense 4 x 4 x 2 (tanh); the "
                         "trainer's is dense 4 x 8 x 2 (tanh)",
                         std::invalid_argument);
    const ActorCritic other_critic(4, 2, {{8}, {8, 8}, Activation::tanh});
    CHECK_THROWS_WITH_AS(trainer.set_parameters(other_critic),
                         doctest::Contains("the given critic is dense 4 x 8 x 8 x 1"),
                         std::invalid_argument);
    // the same networks for another space of two logits
    const ActorCritic binary(4, ActionSpace::multi_binary(1), {{8}, {8}, Activation::tanh});
    CHECK_THROWS_WITH_AS(trainer.set_parameters(binary),
                         "Ppo::set_parameters: the given policy acts in MultiBinary(1); the "
                         "trainer in Discrete(2)",
                         std::invalid_argument);
    CHECK(trainer.policy().actor().parameters() == before);  // nothing was taken
    // the right shapes are taken, and training goes on
    ActorCritic same(4, 2, {{8}, {8}, Activation::tanh});
    Rng rng(9);
    same.init(rng);
    trainer.set_parameters(same);
    CHECK(trainer.policy().actor().parameters() == same.actor().parameters());
    CHECK_NOTHROW(trainer.iterate());
}

TEST_CASE("set_parameters: a recurrent policy of another shape is refused") {
    const PpoConfig config{.n_envs = 2, .n_steps = 16, .batch_size = 16, .n_epochs = 1,
                           .network = {{8}, {8}, Activation::tanh}};
    RecurrentPpo<envs::CueCorridor> trainer(envs::CueCorridor(4), config, {.hidden = 8}, 1);
    const envs::CueCorridor env(4);
    const int obs = observation_size_of(env);
    const ActionSpace space = action_space_of(env);
    // another GRU width, named in the message beside the trainer's
    const std::string given = "RecurrentPpo::set_parameters: the given actor is GRU " +
                              std::to_string(obs) + " -> 16 units, then dense 16 x 8 x ";
    const std::string theirs = "; the trainer's is GRU " + std::to_string(obs) + " -> 8 units";
    CHECK_THROWS_WITH_AS(
        trainer.set_parameters(RecurrentActorCritic(obs, space, config.network, {.hidden = 16})),
        doctest::Contains(given.c_str()),
        std::invalid_argument);
    CHECK_THROWS_WITH_AS(
        trainer.set_parameters(RecurrentActorCritic(obs, space, config.network, {.hidden = 16})),
        doctest::Contains(theirs.c_str()),
        std::invalid_argument);
    // another head (its Adam moments would be written past their end)
    CHECK_THROWS_WITH_AS(trainer.set_parameters(RecurrentActorCritic(
                             obs, space, {{8}, {16}, Activation::tanh}, {.hidden = 8})),
                         doctest::Contains("the given critic"), std::invalid_argument);
    CHECK_NOTHROW(
        trainer.set_parameters(RecurrentActorCritic(obs, space, config.network, {.hidden = 8})));
    CHECK_NOTHROW(trainer.iterate());
}

TEST_CASE("policies: an action space that is not one is refused when the policy is built") {
    // ActionSpace is an aggregate, so such a space is easy to build; training refused it, and
    // evaluation and inference read past the mask with it
    const ActionSpace negative{ActionSpace::Kind::multi_discrete, {5, -2}};
    CHECK_THROWS_WITH_AS(ActorCritic(4, negative, {{8}, {8}, Activation::tanh}),
                         "action space: component 1 has -2 choices, expected 1 to 1048576",
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(
        RecurrentActorCritic(4, negative, {{8}, {8}, Activation::tanh}, {.hidden = 4}),
        doctest::Contains("component 1 has -2 choices"), std::invalid_argument);
    // sizes whose sum overflows an int are refused before they are summed
    const ActionSpace huge{ActionSpace::Kind::multi_discrete, {1 << 30, 1 << 30}};
    CHECK_THROWS_WITH_AS(ActorCritic(4, huge, {{8}, {8}, Activation::tanh}),
                         doctest::Contains("component 0 has 1073741824 choices"),
                         std::invalid_argument);
    // the constructor from trained networks checks the space too
    const ActorCritic ok(4, ActionSpace::multi_discrete({5, 3}), {{8}, {8}, Activation::tanh});
    ActorCritic copy = ok;
    const ActionSpace zero{ActionSpace::Kind::multi_discrete, {8, 0}};
    CHECK_THROWS_WITH_AS(ActorCritic(std::move(copy.actor()), std::move(copy.critic()), zero),
                         doctest::Contains("component 1 has 0 choices"), std::invalid_argument);
}

TEST_CASE("checkpoint: a policy of more logits than one component may have reads back") {
    // 2^20 + 1 logits in three components: a valid space (at most 2^20 choices each, 2^22 in
    // all) that the reader once tried to read as one Discrete component first, and refused
    const ActionSpace space = ActionSpace::multi_discrete({1 << 19, 1 << 19, 1});
    const ActorCritic policy(3, space, {{1}, {1}, Activation::tanh});
    CheckpointSections sections;
    store_policy(sections, policy);
    const ActorCritic back = load_policy(sections, "big.mrl", 3, space);
    CHECK(back.action_space() == space);
    CHECK(back.actor().parameters() == policy.actor().parameters());
    // without the "space" section (files older than it) such a head is no Discrete space
    sections.erase("space");
    CHECK_THROWS_WITH_AS(load_policy(sections, "big.mrl"),
                         "big.mrl: no \"space\" section, and its actor's 1048577 outputs are not "
                         "one Discrete component (1 to 1048576 choices)",
                         CheckpointError);
}

TEST_CASE("observation statistics: sizes, clips and the trainer's clip are checked") {
    CHECK_THROWS_WITH_AS(ObservationNormalizer(-1, 10.0f),
                         "ObservationNormalizer: size -1 and clip 10.000000, expected size >= 1 "
                         "and a finite clip > 0",
                         std::invalid_argument);
    CHECK_THROWS_AS(ObservationNormalizer(3, INFINITY), std::invalid_argument);
    const ObservationNormalizer n(3, 10.0f);
    const std::string bytes = n.encode();
    // a negative size once wrapped the expected length to 8 bytes and read past them
    CHECK_THROWS_WITH_AS(ObservationNormalizer::decode(bytes.substr(0, 8), -1, "s.mrl"),
                         "s.mrl: statistics asked for -1 values, expected >= 1",
                         std::invalid_argument);
    // a clip beyond float's range would be kept as infinity
    for (const double clip : {1e300, 1e-50}) {
        CAPTURE(clip);
        std::string wrong = bytes;
        std::memcpy(wrong.data() + 8, &clip, 8);
        CHECK_THROWS_WITH_AS(ObservationNormalizer::decode(wrong, 3, "s.mrl"),
                             doctest::Contains("expected both finite and > 0 (the clip as a "
                                               "float)"),
                             std::invalid_argument);
    }
    // a trainer takes statistics of its own size and clip only
    PpoConfig config = small_cartpole();
    config.normalize_observations = true;
    config.observation_clip = 10.0f;
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 1);
    CHECK_THROWS_WITH_AS(trainer.set_observation_normalizer(ObservationNormalizer(4, 5.0f)),
                         "Ppo::set_observation_normalizer: statistics clipped at 5.000000, the "
                         "trainer clips at 10.000000 (PpoConfig::observation_clip)",
                         std::invalid_argument);
    CHECK_NOTHROW(trainer.set_observation_normalizer(ObservationNormalizer(4, 10.0f)));
}

TEST_CASE("checkpoint: the statistics beside a policy are read with it, or their absence named") {
    PpoConfig config = small_cartpole();
    config.normalize_observations = true;
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 3);
    trainer.iterate();
    CheckpointSections sections;
    store_training(sections, trainer);
    const std::optional<ObservationNormalizer> stats =
        load_observation_normalizer(sections, "run.mrl", 4);
    REQUIRE(stats);
    CHECK(stats->encode() == trainer.observation_normalizer().encode());
    CHECK_THROWS_WITH_AS(load_observation_normalizer(sections, "run.mrl", 5),
                         doctest::Contains("run.mrl (observation_normalizer)"), CheckpointError);
    // a training checkpoint that says it normalised but lost its statistics
    sections.erase("observation_normalizer");
    CHECK_THROWS_WITH_AS(load_observation_normalizer(sections, "run.mrl", 4),
                         "run.mrl: its \"ppo\" section says normalize_observations 1, and it has "
                         "no \"observation_normalizer\" section",
                         CheckpointError);
    // a damaged "ppo" section cannot tell whether statistics belong beside the policy: named,
    // not read as "none"
    CheckpointSections damaged = sections;
    const std::string field = "normalize_observations 1\n";
    damaged["ppo"].replace(damaged["ppo"].find(field), field.size(), "normalize_observations 7\n");
    CHECK_THROWS_WITH_AS(load_observation_normalizer(damaged, "run.mrl", 4),
                         "run.mrl (ppo): field 'normalize_observations' = '7', expected an integer "
                         "in [0, 1]",
                         CheckpointError);
    // a policy stored alone has none, and says so by returning none
    CheckpointSections policy_only;
    store_policy(policy_only, trainer.policy());
    CHECK_FALSE(load_observation_normalizer(policy_only, "agent.mrl", 4));
    // without normalisation the checkpoint has none either
    Ppo<testing::CartPole> plain(testing::CartPole{}, small_cartpole(), 3);
    CheckpointSections raw;
    store_training(raw, plain);
    CHECK_FALSE(load_observation_normalizer(raw, "raw.mrl", 4));
}

TEST_CASE("restore_training: a file older than the space section, and statistics of another clip") {
    // a MultiDiscrete trainer's checkpoint without its "space" section (files from before it)
    // resumes: the policy is read for the trainer's space (set_parameters refused the
    // Discrete(5) its head alone suggests, after the trainer had begun to change)
    const testing::InvalidActionEnv env(ActionSpace::multi_discrete({3, 2}), 1);
    PpoConfig config{.n_envs = 2, .n_steps = 16, .batch_size = 16, .n_epochs = 1,
                     .network = {{8}, {8}, Activation::tanh}};
    Ppo<testing::InvalidActionEnv> a(env, config, 4);
    a.iterate();
    CheckpointSections sections;
    store_training(sections, a);
    sections.erase("space");
    Ppo<testing::InvalidActionEnv> b(env, config, 5);
    restore_training(sections, "old.mrl", b);
    CHECK(b.policy().actor().parameters() == a.policy().actor().parameters());
    CHECK(b.total_steps() == a.total_steps());
    // statistics clipped otherwise than the trainer, in a file without the "ppo" section that
    // would have said so: refused by name before the trainer changes
    config.normalize_observations = true;
    Ppo<testing::InvalidActionEnv> c(env, config, 4);
    c.iterate();
    CheckpointSections normalised;
    store_training(normalised, c);
    ObservationNormalizer other(c.observation_size(), 3.0f);
    normalised["observation_normalizer"] = other.encode();
    normalised.erase("ppo");
    Ppo<testing::InvalidActionEnv> d(env, config, 6);
    const Vector before = d.policy().actor().parameters();
    CHECK_THROWS_WITH_AS(restore_training(normalised, "run.mrl", d),
                         "run.mrl (observation_normalizer): statistics clipped at 3.000000, the "
                         "trainer clips at 10.000000",
                         CheckpointError);
    CHECK(d.policy().actor().parameters() == before);
    CHECK(d.total_steps() == 0);
}
