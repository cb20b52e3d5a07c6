// Recurrent Maskable PPO (maskrl/recurrent_ppo.hpp): the memory is used (the cue corridor),
// masks hold in collection and update, the state is carried and replayed, truncation
// bootstraps with the state, the same seed gives the same bits, and bad settings are refused.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <vector>

#include "maskrl/checkpoint.hpp"
#include "maskrl/envs/cue_corridor.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/recurrent_policy.hpp"
#include "maskrl/recurrent_ppo.hpp"
#include "maskrl/training_state.hpp"

using namespace maskrl;
using envs::CueCorridor;

namespace {

// The settings of the memoryless test in unit-cue-corridor.cpp, so both see the same budget.
PpoConfig cue_config() {
    return {.n_envs = 8, .n_steps = 72, .batch_size = 144, .n_epochs = 4, .ent_coef = 0.0f,
            .learning_rate = 1e-3f, .network = {{32}, {32}, Activation::tanh}};
}

// Greedy success over 1 000 episodes the training never saw.
template <class Policy>
double held_out_success(const Policy& policy) {
    return evaluate(policy, CueCorridor(8), {.episodes = 1000, .seed = 424242}).success_rate();
}

// Observation: [steps so far / 10]; two actions, action 1 forbidden on odd steps; reward 1 a
// step; truncated after 6 steps (never terminated).
class TimeLimited {
  public:
    static constexpr int observation_size = 1;
    static constexpr int action_count = 2;
    void reset(std::uint64_t, std::span<float> obs) {
        t_ = 0;
        obs[0] = 0.0f;
    }
    StepResult step(int action, std::span<float> obs) {
        if (action == 1 && t_ % 2 == 1) throw std::logic_error("TimeLimited: a masked action");
        ++t_;
        obs[0] = static_cast<float>(t_) / 10.0f;
        return {1.0f, false, t_ == 6};
    }
    Mask<action_count> action_mask() const {
        Mask<action_count> mask;
        mask.set(0, true);
        mask.set(1, t_ % 2 == 0);
        return mask;
    }

  private:
    int t_ = 0;
};

}  // namespace

TEST_CASE("recurrent ppo: a GRU policy solves the cue corridor where an MLP stays at chance") {
    // The same budget for both (40 iterations, 2 560 episodes); held-out greedy success over
    // 1 000 episodes. Memoryless: the fork looks the same whatever the cue, so any such policy is
    // right half the time (0.5 +- 0.06 is 3.8 binomial deviations). The GRU reaches 100 % in
    // 20 iterations on every seed tried (1 to 4); the test asks 95 %.
    Ppo<CueCorridor> mlp(CueCorridor(8), cue_config(), 3);
    for (int i = 0; i < 40; ++i) mlp.iterate();
    const double mlp_rate = held_out_success(mlp.policy());
    for (std::uint64_t seed : {1, 2, 3}) {
        RecurrentPpo<CueCorridor> gru(CueCorridor(8), cue_config(), {.hidden = 32}, seed);
        for (int i = 0; i < 40; ++i) gru.iterate();
        const double gru_rate = held_out_success(gru.policy());
        MESSAGE("cue corridor, seed ", seed, ": GRU ", gru_rate, ", MLP ", mlp_rate);
        CHECK(gru_rate >= 0.95);
    }
    CHECK(mlp_rate > 0.44);
    CHECK(mlp_rate < 0.56);
}

TEST_CASE("recurrent ppo: the actor's memory is what solves it (actor GRU alone, critic GRU alone)") {
    // A recurrent actor with an MLP critic still learns the cue (the critic cannot predict the
    // outcome, but the policy gradient needs no more); a recurrent critic with an MLP actor
    // cannot act on what it remembers and stays at chance.
    RecurrentPpo<CueCorridor> actor_only(CueCorridor(8), cue_config(),
                                         {.hidden = 32, .critic_recurrent = false}, 1);
    RecurrentPpo<CueCorridor> critic_only(CueCorridor(8), cue_config(),
                                          {.hidden = 32, .actor_recurrent = false}, 1);
    CHECK(actor_only.policy().critic().state_size() == 0);
    CHECK(critic_only.policy().actor().state_size() == 0);
    for (int i = 0; i < 60; ++i) {
        actor_only.iterate();
        critic_only.iterate();
    }
    const double a = held_out_success(actor_only.policy()), c = held_out_success(critic_only.policy());
    MESSAGE("actor GRU only ", a, ", critic GRU only ", c);
    CHECK(a >= 0.95);
    CHECK(c > 0.44);
    CHECK(c < 0.56);
}

TEST_CASE("recurrent ppo: the update replays the collection (ratio 1 on the first pass)") {
    // One epoch of one minibatch: the update recomputes every step's log-probability from the
    // stored sequence start states, episode starts and masks with the parameters that collected
    // them, so each ratio is 1 up to rounding (a state not carried across the rollout boundary,
    // or a mask not re-applied, would show here). 44 steps of 9-step episodes in sequences of
    // 8: episodes straddle rollouts and sequences, and every copy's last sequence is padded.
    PpoConfig config = cue_config();
    config.n_steps = 44;
    config.n_epochs = 1;
    config.batch_size = 44 * 8;
    RecurrentPpo<CueCorridor> trainer(CueCorridor(8), config, {.hidden = 16, .sequence_length = 8}, 5);
    CHECK(trainer.sequences_per_copy() == 6);
    CHECK(trainer.sequences_per_minibatch() == 48);
    for (int i = 0; i < 12; ++i) {
        const IterationStats s = trainer.iterate();
        CHECK(std::abs(s.approx_kl) < 1e-6);
        CHECK(s.clip_fraction == 0.0f);
        CHECK(s.epochs_run == 1);
    }
    // and the policy did change meanwhile (the replay is not of a fixed policy)
    RecurrentPpo<CueCorridor> fresh(CueCorridor(8), config, {.hidden = 16, .sequence_length = 8}, 5);
    CHECK(fresh.policy().actor().head().parameters() != trainer.policy().actor().head().parameters());
}

TEST_CASE("recurrent ppo: every collected action is allowed by the mask stored with it") {
    PpoConfig config = cue_config();
    RecurrentPpo<CueCorridor> trainer(CueCorridor(5), config, {.hidden = 8}, 9);
    for (int i = 0; i < 3; ++i) {
        trainer.iterate();
        const auto r = trainer.rollout();
        for (Eigen::Index j = 0; j < r.masks.cols(); ++j)
            REQUIRE(r.masks(r.actions[static_cast<std::size_t>(j)], j));
    }
}

TEST_CASE("recurrent ppo: truncation bootstraps from the final observation with the episode's state") {
    // TimeLimited's episodes are cut after 6 steps. Replaying the critic from a zero state over
    // an episode's observations and then its final one must give the stored bootstrap value;
    // the same final observation from a zero state gives another value (the state matters).
    PpoConfig config{.n_envs = 2, .n_steps = 13, .batch_size = 26, .n_epochs = 2,
                     .network = {{8}, {8}, Activation::tanh}};
    RecurrentPpo<TimeLimited> trainer(TimeLimited{}, config, {.hidden = 6, .sequence_length = 5}, 4);
    trainer.iterate();  // the parameters move away from the initial ones
    trainer.collect_rollout();
    const auto r = trainer.rollout();
    const RecurrentNet& critic = trainer.policy().critic();
    int checked = 0;
    for (int e = 0; e < 2; ++e) {
        for (int t = 0; t < 13; ++t) {
            const auto i = static_cast<std::size_t>(t * 2 + e);
            if (r.ends[i] != StepEnd::truncated) continue;
            const int first = t - 5;  // the episode's first step, within this rollout?
            if (first < 0) continue;
            REQUIRE(r.episode_starts[static_cast<std::size_t>(first * 2 + e)] == 1);
            Matrix obs(1, 7);
            for (int k = 0; k < 6; ++k) obs(0, k) = r.observations(0, (first + k) * 2 + e);
            obs(0, 6) = 0.6f;  // the final observation: 6 steps / 10
            std::vector<std::uint8_t> starts(7, 0);
            starts[0] = 1;
            RecurrentWorkspace ws;
            const Matrix zero = Matrix::Zero(critic.state_size(), 1);
            const Matrix& values = critic.forward(obs, starts, zero, ws);
            CHECK(values(0, 6) == doctest::Approx(r.bootstrap_values[i]).epsilon(1e-5));
            for (int k = 0; k < 6; ++k)
                CHECK(values(0, k) == doctest::Approx(r.values[(first + k) * 2 + e]).epsilon(1e-5));
            const Matrix alone = obs.col(6);
            const std::uint8_t one = 1;
            RecurrentWorkspace ws2;
            CHECK(std::abs(critic.forward(alone, {&one, 1}, zero, ws2)(0, 0) - r.bootstrap_values[i]) > 1e-4);
            ++checked;
        }
    }
    CHECK(checked >= 2);
}

TEST_CASE("recurrent ppo: the same seed gives the same bits, another seed other bits") {
    PpoConfig config = cue_config();
    const RecurrentConfig rec{.hidden = 16, .sequence_length = 10};
    RecurrentPpo<CueCorridor> a(CueCorridor(8), config, rec, 11), b(CueCorridor(8), config, rec, 11),
        c(CueCorridor(8), config, rec, 12);
    for (int i = 0; i < 4; ++i) {
        const IterationStats sa = a.iterate(), sb = b.iterate();
        c.iterate();
        CHECK(sa.policy_loss == sb.policy_loss);
        CHECK(sa.value_loss == sb.value_loss);
    }
    CHECK(a.policy().actor().gru().parameters() == b.policy().actor().gru().parameters());
    CHECK(a.policy().actor().head().parameters() == b.policy().actor().head().parameters());
    CHECK(a.policy().critic().gru().parameters() == b.policy().critic().gru().parameters());
    CHECK(a.state().actor == b.state().actor);
    CHECK(a.policy().actor().gru().parameters() != c.policy().actor().gru().parameters());
}

TEST_CASE("recurrent ppo: settings it cannot honour are refused, naming them") {
    const auto refused = [](PpoConfig config, RecurrentConfig rec, const char* what) {
        try {
            RecurrentPpo<CueCorridor> trainer(CueCorridor(4), config, rec, 1);
            FAIL("accepted");
        } catch (const std::invalid_argument& e) {
            CHECK(std::string(e.what()).find(what) != std::string::npos);
        }
    };
    PpoConfig config = cue_config();
    refused(config, {.hidden = 0}, "hidden");
    refused(config, {.sequence_length = 0}, "sequence_length");
    refused(config, {.actor_recurrent = false, .critic_recurrent = false}, "neither");
    PpoConfig threads = config;
    threads.learner_threads = 2;
    refused(threads, {}, "learner_threads");
    PpoConfig bf16 = config;
    bf16.precision = Precision::bf16;
    refused(bf16, {}, "bf16");
}

TEST_CASE("recurrent evaluate: the state carries within an episode and restarts with the next") {
    // A trained GRU policy run twice on the same seeds gives the same episodes (the state is
    // zeroed at each reset, not carried from the episode before).
    RecurrentPpo<CueCorridor> trainer(CueCorridor(8), cue_config(), {.hidden = 32}, 2);
    for (int i = 0; i < 30; ++i) trainer.iterate();
    const EvaluateOptions options{.episodes = 50, .seed = 8, .deterministic = false};
    const EvaluationResult one = evaluate(trainer.policy(), CueCorridor(8), options);
    const EvaluationResult two = evaluate(trainer.policy(), CueCorridor(8), options);
    CHECK(one.returns == two.returns);
    CHECK(one.success_rate() > 0.9);
    CHECK(one.invalid_actions == 0);
    CHECK_THROWS_AS(evaluate(trainer.policy(), TimeLimited{}, options), std::invalid_argument);
}

TEST_CASE("recurrent checkpoints: the policy reads back whole, and each loader refuses the other's file") {
    RecurrentPpo<CueCorridor> trainer(CueCorridor(8), cue_config(),
                                      {.hidden = 12, .critic_recurrent = false}, 6);
    trainer.iterate();
    CheckpointSections sections;
    store_policy(sections, trainer.policy());
    CHECK(sections.count("actor.gru") == 1);
    CHECK(sections.count("critic.gru") == 0);
    const RecurrentActorCritic back =
        load_recurrent_policy(decode_checkpoint(encode_checkpoint(sections), "mem"), "mem", 4, 3);
    CHECK(back.actor().gru().parameters() == trainer.policy().actor().gru().parameters());
    CHECK(back.actor().head().parameters() == trainer.policy().actor().head().parameters());
    CHECK(back.critic().head().parameters() == trainer.policy().critic().head().parameters());
    CHECK_FALSE(back.critic().recurrent());
    const EvaluateOptions options{.episodes = 30, .seed = 3, .deterministic = false};
    CHECK(evaluate(back, CueCorridor(8), options).returns ==
          evaluate(trainer.policy(), CueCorridor(8), options).returns);
    CHECK_THROWS_WITH_AS(load_policy(sections, "mem"),
                         doctest::Contains("recurrent policy"), CheckpointError);
    Ppo<CueCorridor> plain(CueCorridor(8), cue_config(), 1);
    CheckpointSections plain_sections;
    store_policy(plain_sections, plain.policy());
    CHECK_THROWS_WITH_AS(load_recurrent_policy(plain_sections, "plain"),
                         doctest::Contains("without memory"), CheckpointError);
    // damaged GRU sections are refused, naming the section
    CheckpointSections cut = sections;
    cut["actor.gru"].resize(cut["actor.gru"].size() - 4);
    CHECK_THROWS_WITH_AS(load_recurrent_policy(cut, "cut"), doctest::Contains("actor.gru"),
                         CheckpointError);
    CheckpointSections wrong = sections;
    wrong["actor.gru"] = encode_gru(Gru(4, 7));  // a head of 12 inputs over 7 units
    CHECK_THROWS_WITH_AS(load_recurrent_policy(wrong, "wrong"), doctest::Contains("12 inputs"),
                         CheckpointError);
    CHECK_THROWS_WITH_AS(load_recurrent_policy(sections, "mem", 5, 3),
                         doctest::Contains("5"), CheckpointError);
}

TEST_CASE("recurrent checkpoints: a resumed run ends with the uninterrupted run's bits") {
    const RecurrentConfig rec{.hidden = 16, .sequence_length = 10};
    RecurrentPpo<CueCorridor> whole(CueCorridor(8), cue_config(), rec, 21);
    for (int i = 0; i < 3; ++i) whole.iterate();
    whole.reset_copies();  // where the interrupted run resumes (as maskrl-nav at a stage's end)
    for (int i = 0; i < 3; ++i) whole.iterate();

    RecurrentPpo<CueCorridor> first(CueCorridor(8), cue_config(), rec, 21);
    for (int i = 0; i < 3; ++i) first.iterate();
    CheckpointSections sections;
    store_training(sections, first);
    const auto bytes = encode_checkpoint(sections);
    RecurrentPpo<CueCorridor> second(CueCorridor(8), cue_config(), rec, 999);
    restore_training(decode_checkpoint(bytes, "ck"), "ck", second);
    CHECK(second.total_steps() == first.total_steps());
    second.reset_copies();
    for (int i = 0; i < 3; ++i) second.iterate();
    CHECK(second.policy().actor().gru().parameters() == whole.policy().actor().gru().parameters());
    CHECK(second.policy().critic().head().parameters() ==
          whole.policy().critic().head().parameters());
    CHECK(second.optimizer(0).first_moment == whole.optimizer(0).first_moment);
    CHECK(second.optimizer(3).steps == whole.optimizer(3).steps);

    // another shape or other settings are refused, and leave the trainer untouched
    RecurrentPpo<CueCorridor> other(CueCorridor(8), cue_config(), {.hidden = 16, .sequence_length = 8}, 1);
    const VectorOf<float> before = other.policy().actor().gru().parameters();
    CHECK_THROWS_WITH_AS(restore_training(decode_checkpoint(bytes, "ck"), "ck", other),
                         doctest::Contains("sequence_length"), CheckpointError);
    CHECK(other.policy().actor().gru().parameters() == before);
    PpoConfig changed = cue_config();
    changed.gamma = 0.9f;
    RecurrentPpo<CueCorridor> third(CueCorridor(8), changed, rec, 1);
    CHECK_THROWS_WITH_AS(restore_training(decode_checkpoint(bytes, "ck"), "ck", third),
                         doctest::Contains("gamma"), CheckpointError);
}

TEST_CASE("recurrent act: a batch stepped with a RecurrentState acts as each copy alone") {
    // Two copies stepped together with act() (greedy) choose at every step what each copy's own
    // GRU state, carried one column at a time, makes most probable under its mask.
    RecurrentPpo<CueCorridor> trainer(CueCorridor(8), cue_config(), {.hidden = 16}, 4);
    for (int i = 0; i < 3; ++i) trainer.iterate();
    const RecurrentActorCritic& policy = trainer.policy();
    CueCorridor envs[2] = {CueCorridor(8), CueCorridor(8)};
    std::array<std::array<float, 4>, 2> obs{};
    for (int c = 0; c < 2; ++c) envs[c].reset(static_cast<std::uint64_t>(c) + 1, obs[c]);
    RecurrentState state = policy.initial_state(2);
    RecurrentActWorkspace ws;
    RecurrentWorkspace alone_ws;
    Matrix columns(4, 2), alone_state[2] = {Matrix::Zero(16, 1), Matrix::Zero(16, 1)};
    MaskMatrix masks(3, 2);
    std::array<int, 2> actions{};
    const std::uint8_t no_start = 0;
    int compared = 0;
    for (int step = 0; step < 9; ++step) {  // both episodes last 9 steps
        for (int c = 0; c < 2; ++c)
            for (int k = 0; k < 4; ++k) columns(k, c) = obs[c][static_cast<std::size_t>(k)];
        for (int c = 0; c < 2; ++c)
            for (int a = 0; a < 3; ++a) masks(a, c) = envs[c].action_mask().allowed(a);
        policy.act(columns, masks, state, nullptr, true, actions, ws);
        for (int c = 0; c < 2; ++c) {
            const Matrix logits =
                policy.actor().forward(columns.col(c), {&no_start, 1}, alone_state[c], alone_ws);
            alone_state[c] = policy.actor().states(alone_ws);
            int best = -1;
            for (int a = 0; a < 3; ++a)
                if (masks(a, c) && (best < 0 || logits(a, 0) > logits(best, 0))) best = a;
            CHECK(actions[static_cast<std::size_t>(c)] == best);
            CHECK((state.actor.col(c) - alone_state[c]).cwiseAbs().maxCoeff() < 1e-6f);
            ++compared;
            envs[c].step(actions[static_cast<std::size_t>(c)], obs[c]);
        }
    }
    CHECK(compared == 18);
    CHECK(state.actor.col(0) != state.actor.col(1));  // two episodes, two memories
    CHECK_THROWS_AS(policy.act(columns, masks, state, nullptr, false, actions, ws),
                    std::invalid_argument);  // sampling needs a generator
}

TEST_CASE("recurrent act: a NaN observation or an all-masked row is refused, the memory kept") {
    RecurrentPpo<CueCorridor> trainer(CueCorridor(8), cue_config(), {.hidden = 16}, 4);
    const RecurrentActorCritic& policy = trainer.policy();
    RecurrentState state = policy.initial_state(1);
    RecurrentActWorkspace ws;
    std::array<int, 1> action{};
    Matrix obs = Matrix::Constant(4, 1, 0.5f);
    MaskMatrix open = MaskMatrix::Constant(3, 1, true);
    policy.act(obs, open, state, nullptr, true, action, ws);  // a state that is not all zeros
    const Matrix before = state.actor;
    obs(2, 0) = std::nanf("");
    CHECK_THROWS_WITH_AS(policy.act(obs, open, state, nullptr, true, action, ws),
                         doctest::Contains("a NaN or infinite observation"), NonFiniteError);
    CHECK(state.actor == before);
    obs(2, 0) = 0.5f;
    CHECK_THROWS_WITH_AS(policy.act(obs, MaskMatrix::Constant(3, 1, false), state, nullptr,
                                    true, action, ws),
                         doctest::Contains("masked in the mask given to RecurrentActorCritic::act"),
                         AllMaskedError);
    CHECK(state.actor == before);
    // with two copies, the refusal names the one whose mask allows nothing
    RecurrentState two = policy.initial_state(2);
    MaskMatrix second_closed = MaskMatrix::Constant(3, 2, true);
    second_closed.col(1).setConstant(false);
    std::array<int, 2> actions{};
    CHECK_THROWS_WITH_AS(policy.act(Matrix::Constant(4, 2, 0.5f), second_closed, two, nullptr,
                                    true, actions, ws),
                         doctest::Contains("RecurrentActorCritic::act (sample 1)"),
                         AllMaskedError);
    const RecurrentActorCritic none;
    CHECK_THROWS_WITH_AS(none.act(obs, open, state, nullptr, true, action, ws),
                         doctest::Contains("default-constructed policy"), std::logic_error);
}
