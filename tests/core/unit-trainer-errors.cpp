// The trainer after an exception (usable again, counters as before the failed call) and the
// memory estimate that refuses impossible settings before anything is allocated.
#include <doctest/doctest.h>

#include <cmath>
#include <utility>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#include <malloc.h>
#define MASKRL_TEST_MALLINFO 1
#endif

#include "cartpole.hpp"
#include "maskrl/envs/nav/learner.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/recurrent_ppo.hpp"
#include "maskrl/training_memory.hpp"

using namespace maskrl;

namespace {
// A one-step task on an 8 x 32 x 32 grid of noise: big enough that conv trunks dominate what a
// trainer holds.
struct NoiseGrid {
    static constexpr GridShape observation_shape{8, 32, 32};
    static constexpr int observation_size = 8 * 32 * 32;
    static constexpr int action_count = 4;
    void reset(std::uint64_t seed, std::span<float> obs) {
        Rng rng(seed);
        for (float& v : obs) v = static_cast<float>(rng.uniform());
    }
    StepResult step(int action, std::span<float>) { return {action == 0 ? 1.0f : 0.0f, true}; }
};
// A two-action task whose copies fail on cue: `fail_at` counts step() calls over all copies
// (shared), and the call with that number returns a NaN observation or throws.
struct Faults {
    long long calls = 0;
    long long fail_at = -1;
    bool nan = true;  // else throw std::runtime_error
};

struct FaultyEnv {
    static constexpr int observation_size = 2;
    static constexpr int action_count = 2;
    Faults* faults = nullptr;
    int t = 0;
    void reset(std::uint64_t, std::span<float> obs) {
        t = 0;
        obs[0] = 0.0f;
        obs[1] = 1.0f;
    }
    StepResult step(int a, std::span<float> obs) {
        ++t;
        obs[0] = static_cast<float>(t) * 0.1f;
        obs[1] = static_cast<float>(a);
        if (++faults->calls == faults->fail_at) {
            if (!faults->nan) throw std::runtime_error("sensor unplugged");
            obs[0] = std::nanf("");
        }
        return {.reward = static_cast<float>(a), .terminated = t == 5};
    }
};

PpoConfig small_config() {
    PpoConfig c;
    c.n_envs = 2;
    c.n_steps = 4;
    c.batch_size = 4;
    c.n_epochs = 1;
    c.network = {{8}, {8}, Activation::tanh};
    return c;
}
}  // namespace

TEST_CASE("ppo: after a NaN observation the trainer resets its copies and trains on") {
    Faults faults{.fail_at = 11};  // in the second iteration (8 calls each)
    Ppo<FaultyEnv> trainer(FaultyEnv{&faults}, small_config(), 3);
    trainer.iterate();
    CHECK(trainer.total_steps() == 8);
    CHECK_THROWS_AS(trainer.iterate(), NonFiniteError);
    CHECK(trainer.total_steps() == 8);  // the discarded steps are not counted
    CHECK(trainer.iterations() == 1);
    const IterationStats st = trainer.iterate();  // fresh episodes: no NaN left behind
    CHECK(st.total_steps == 16);
    CHECK(trainer.iterations() == 2);
    CHECK(std::isfinite(st.policy_loss));
    // the episodes of the discarded rollout are not reported: the copies started afresh, 4
    // steps each, so none of their 5-step episodes has ended yet
    CHECK(st.episodes.empty());
    // and they end in the next rollout, both at 5 steps (the counts did not carry over)
    const IterationStats next = trainer.iterate();
    REQUIRE(next.episodes.size() == 2);
    for (const EpisodeRecord& e : next.episodes) CHECK(e.length == 5);
}

TEST_CASE("ppo: an exception from step() leaves the counters as before the call") {
    Faults faults{.fail_at = 3, .nan = false};
    Ppo<FaultyEnv> trainer(FaultyEnv{&faults}, small_config(), 3);
    const Vector before = trainer.policy().actor().parameters();
    CHECK_THROWS_WITH_AS(trainer.iterate(), "sensor unplugged", std::runtime_error);
    CHECK(trainer.total_steps() == 0);
    CHECK(trainer.iterations() == 0);
    CHECK(trainer.policy().actor().parameters() == before);  // nothing was learnt from it
    faults.fail_at = faults.calls + 5;  // once more, in the middle of the next rollout
    CHECK_THROWS_AS(trainer.iterate(), std::runtime_error);
    CHECK(trainer.total_steps() == 0);
    trainer.iterate();
    trainer.iterate();
    CHECK(trainer.total_steps() == 16);
    CHECK(trainer.iterations() == 2);
}

TEST_CASE("training memory: the parts follow the settings") {
    PpoConfig c = small_config();
    c.network = {{64, 64}, {64, 64}, Activation::tanh};
    const TrainingMemory m = estimate_training_memory(4, ActionSpace::discrete(2), c, 100);
    // actor 4-64-64-2 (4 610 parameters), critic 4-64-64-1 (4 545): weights, gradients and two
    // Adam moments of 4 bytes each
    CHECK(m.networks == doctest::Approx(16.0 * (4610 + 4545)));
    PpoConfig twice = c;
    twice.n_steps *= 2;
    const TrainingMemory m2 = estimate_training_memory(4, ActionSpace::discrete(2), twice, 100);
    CHECK(m2.rollout == doctest::Approx(2 * m.rollout));
    CHECK(m2.networks == m.networks);
    CHECK(m.total() == doctest::Approx(m.rollout + m.networks + m.workspaces + m.environments));
}

TEST_CASE("training memory: a recurrent trainer's GRUs are counted") {
    PpoConfig c = small_config();
    c.network = {{64, 64}, {64, 64}, Activation::tanh};
    const TrainingMemory mlp = estimate_training_memory(4, ActionSpace::discrete(2), c, 100);
    const TrainingMemory gru = estimate_recurrent_training_memory(
        4, ActionSpace::discrete(2), c, {.hidden = 256, .networks = 2, .sequence_length = 4}, 100);
    // each GRU 4 -> 256 holds 3 x 256 x (4 + 256) + 2 x 768 = 201 216 parameters, and the
    // heads' first layers read 256 values instead of 4 (252 x 64 more weights); 16 bytes each
    CHECK(gru.networks == doctest::Approx(mlp.networks + 2 * 16.0 * (201216 + 252 * 64)));
    CHECK(gru.workspaces > mlp.workspaces);
    CHECK(gru.rollout > mlp.rollout);  // the states kept at the sequence starts
    const TrainingMemory actor_only = estimate_recurrent_training_memory(
        4, ActionSpace::discrete(2), c, {.hidden = 256, .networks = 1, .sequence_length = 4}, 100);
    CHECK(actor_only.total() > mlp.total());
    CHECK(actor_only.total() < gru.total());
    // a GRU of 4 096 units cannot pass for a few kilobytes (it did when only the heads counted)
    const TrainingMemory big = estimate_recurrent_training_memory(
        48, ActionSpace::discrete(5), c, {.hidden = 4096, .networks = 2, .sequence_length = 16},
        100);
    CHECK(big.networks > 1.6e9);
    CHECK_THROWS_WITH_AS(check_training_memory(big, c, 7e8), doctest::Contains("networks 1.6"),
                         std::invalid_argument);
}

TEST_CASE("training memory: conv trunks are counted from the environment's grid") {
    PpoConfig c = small_config();
    c.network = {{64}, {64}, Activation::relu, {ConvLayer::conv(16, 3)}};
    const ActionSpace space = ActionSpace::discrete(4);
    const GridShape grid{8, 32, 32};
    const TrainingMemory flat = estimate_training_memory(8192, space, c, 0);
    const TrainingMemory conv = estimate_training_memory(8192, space, c, 0, grid);
    // each trunk conv16k3 has 16 x (8 x 9 + 1) = 1 168 parameters, and its dense layers read
    // its 16 x 30 x 30 = 14 400 values instead of the 8 192 of the grid
    const double dense = (14400.0 - 8192.0) * 64;
    CHECK(conv.networks == doctest::Approx(flat.networks + 16.0 * 2 * (1168 + dense)));
    CHECK(conv.workspaces > flat.workspaces);
    CHECK(conv.rollout == flat.rollout);
    // 1 x 64 x 64 through conv4095k1: 16.8 M values into 64 units, 1.07 G weights a network,
    // which was estimated as a few megabytes (the observation's 4 096 values into 64 units)
    PpoConfig wide = c;
    wide.network.conv = {ConvLayer::conv(4095, 1)};
    const TrainingMemory big =
        estimate_training_memory(4096, space, wide, 0, GridShape{1, 64, 64});
    CHECK(big.networks > 3.4e10);
    CHECK_THROWS_WITH_AS(check_training_memory(big, wide, 1e10), doctest::Contains("networks 3"),
                         std::invalid_argument);
    // a trunk that does not fit its grid counts nothing here: the network's constructor names it
    PpoConfig unfit = c;
    unfit.network.conv = {ConvLayer::conv(16, 40)};
    CHECK(estimate_training_memory(8192, space, unfit, 0, grid).networks == flat.networks);
}

TEST_CASE("training memory: an impossible configuration is refused by name before allocating") {
    PpoConfig c;
    c.n_envs = 4096;
    c.n_steps = 1 << 24;  // 2^36 steps of 4 floats: about 3 TB
    const auto make = [&] { Ppo<testing::CartPole> trainer(testing::CartPole{}, c, 1); };
    CHECK_THROWS_WITH_AS(make(),
                         doctest::Contains("PpoConfig: n_envs 4096 x n_steps 16777216 with these "
                                           "networks needs about"),
                         std::invalid_argument);
    // the recurrent trainer checks before allocating too
    const auto make_recurrent = [&] {
        RecurrentPpo<testing::CartPole> trainer(testing::CartPole{}, c, {.hidden = 8}, 1);
    };
    CHECK_THROWS_WITH_AS(make_recurrent(),
                         doctest::Contains("PpoConfig: n_envs 4096 x n_steps 16777216 with these "
                                           "networks needs about"),
                         std::invalid_argument);
    // a given budget is checked the same way, and the message gives the parts
    PpoConfig small = small_config();
    const TrainingMemory m = estimate_training_memory(4, ActionSpace::discrete(2), small, 64);
    CHECK_NOTHROW(check_training_memory(m, small, m.total()));
    CHECK_THROWS_WITH_AS(check_training_memory(m, small, m.total() - 1),
                         doctest::Contains("(rollout "), std::invalid_argument);
    // the paper's networks (actor 707 846, critic 2 723 841 parameters: 55 MB with gradients
    // and Adam) are accepted here
    PpoConfig paper = maskrl::envs::nav::paper_learner(1 << 20);
    const TrainingMemory mp = estimate_training_memory(48, ActionSpace::discrete(6), paper, 4096);
    CHECK(mp.networks == doctest::Approx(16.0 * (707846 + 2723841)));
    CHECK_NOTHROW(check_training_memory(mp, paper));
}

#ifdef MASKRL_TEST_MALLINFO
TEST_CASE("training memory: the estimate covers what a trainer holds") {
    for (const bool paper_networks : {false, true}) {
        PpoConfig c;  // the rollout dominates with small networks, the networks with the paper's
        c.n_envs = 8;
        c.n_steps = paper_networks ? 64 : 4096;
        c.n_epochs = 1;
        if (paper_networks) c.network = maskrl::envs::nav::paper_networks();
        const TrainingMemory m =
            estimate_training_memory(4, ActionSpace::discrete(2), c, sizeof(testing::CartPole));
        const auto in_use = [] {
            const struct mallinfo2 info = mallinfo2();
            return static_cast<double>(info.uordblks + info.hblkhd);
        };
        const double before = in_use();
        {
            Ppo<testing::CartPole> trainer(testing::CartPole{}, c, 1);
            trainer.iterate();  // the workspaces take their size in the first update
            const double held = in_use() - before;
            INFO("paper networks " << paper_networks << ": estimate " << m.total() << " held "
                                   << held);
            // measured: 1.13 times what is held for both (3.0 MB and 80 MB estimated)
            CHECK(m.total() >= 0.95 * held);
            CHECK(m.total() <= 1.5 * held);
        }
    }
}

TEST_CASE("training memory: the estimate covers what a conv trainer holds") {
    for (const bool two_layers : {false, true}) {
        PpoConfig c;
        c.n_envs = 4;
        c.n_steps = 128;
        c.n_epochs = 1;
        c.batch_size = 64;
        c.network = {{64}, {64}, Activation::relu, {ConvLayer::conv(16, 3)}};
        if (two_layers)
            c.network.conv = {ConvLayer::conv(32, 3), ConvLayer::maxpool2(), ConvLayer::conv(32, 3)};
        const TrainingMemory m = estimate_training_memory(
            NoiseGrid::observation_size, ActionSpace::discrete(4), c, sizeof(NoiseGrid),
            NoiseGrid::observation_shape);
        const auto in_use = [] {
            const struct mallinfo2 info = mallinfo2();
            return static_cast<double>(info.uordblks + info.hblkhd);
        };
        const double before = in_use();
        {
            Ppo<NoiseGrid> trainer(NoiseGrid{}, c, 1);
            trainer.iterate();
            const double held = in_use() - before;
            INFO("two layers " << two_layers << ": estimate " << m.total() << " held " << held);
            // measured: 1.21 and 1.05 times what is held (212 MB and 309 MB estimated); the
            // estimate without the trunks was 1.69 times for one layer (the dense layers'
            // input counted three times), and for a wide trunk far too low
            CHECK(m.total() >= 0.95 * held);
            CHECK(m.total() <= 1.5 * held);
        }
    }
}

TEST_CASE("training memory: the recurrent estimate covers what a recurrent trainer holds") {
    for (const int hidden : {256, 1024}) {
        PpoConfig c;
        c.n_envs = 8;
        c.n_steps = 64;
        c.n_epochs = 1;
        c.batch_size = 64;
        c.network = {{64, 64}, {64, 64}, Activation::tanh};
        const TrainingMemory m = estimate_recurrent_training_memory(
            4, ActionSpace::discrete(2), c,
            {.hidden = hidden, .networks = 2, .sequence_length = 16}, sizeof(testing::CartPole));
        const auto in_use = [] {
            const struct mallinfo2 info = mallinfo2();
            return static_cast<double>(info.uordblks + info.hblkhd);
        };
        const double before = in_use();
        {
            RecurrentPpo<testing::CartPole> trainer(testing::CartPole{}, c,
                                                    {.hidden = hidden, .sequence_length = 16}, 1);
            trainer.iterate();
            const double held = in_use() - before;
            INFO("hidden " << hidden << ": estimate " << m.total() << " held " << held);
            // measured: 1.13 and 1.02 times what is held (9.6 MB and 110 MB estimated)
            CHECK(m.total() >= 0.95 * held);
            CHECK(m.total() <= 1.5 * held);
        }
    }
}
#endif

TEST_CASE("ppo: a non-finite loss stops the update by name, and the next iteration trains on") {
    // the critic's output bias at 3e38: the values are finite, and the value loss, their
    // squared error, overflows
    Faults faults;
    Ppo<FaultyEnv> trainer(FaultyEnv{&faults}, small_config(), 3);
    Vector& critic = trainer.policy().critic().parameters();
    critic(critic.size() - 1) = 3e38f;
    CHECK_THROWS_WITH_AS(trainer.iterate(), doctest::Contains("non-finite loss"),
                         NonFiniteLossError);
    // the rollout was collected and counted, the iteration was not
    CHECK(trainer.total_steps() == 8);
    CHECK(trainer.iterations() == 0);
    trainer.policy().critic().parameters()(critic.size() - 1) = 0.0f;
    const IterationStats st = trainer.iterate();
    CHECK(trainer.iterations() == 1);
    CHECK(std::isfinite(st.value_loss));
}

TEST_CASE("ppo update: the gradient clip, together or per network, and a non-finite norm") {
    PpoConfig c;
    c.max_grad_norm = 0.5f;
    // together: one factor from the norm of both, 0.5 / (5 + 1e-6) for norms 3 and 4
    c.clip_grad_per_network = false;
    detail::ClipScales s = detail::clip_scales(c, 9.0, 16.0, "PPO update 1");
    CHECK(s.actor == doctest::Approx(0.5 / (5.0 + 1e-6)).epsilon(1e-6));
    CHECK(s.critic == s.actor);
    // apart: each its own, and a norm under the bound is left alone
    c.clip_grad_per_network = true;
    s = detail::clip_scales(c, 9.0, 0.04, "PPO update 1");
    CHECK(s.actor == doctest::Approx(0.5 / (3.0 + 1e-6)).epsilon(1e-6));
    CHECK(s.critic == 1.0f);
    CHECK_THROWS_WITH_AS(detail::clip_scales(c, INFINITY, 1.0, "PPO update 7"),
                         "PPO update 7: non-finite gradient (actor)", NonFiniteLossError);
    CHECK_THROWS_WITH_AS(detail::clip_scales(c, 1.0, std::nan(""), "PPO update 7"),
                         "PPO update 7: non-finite gradient (critic)", NonFiniteLossError);
}

TEST_CASE("ppo update: target_kl ends the update before the step that would exceed it") {
    // 3 epochs of 4 minibatches; approx_kl as the fake gradient pass reports it
    PpoConfig c;
    c.n_epochs = 3;
    const auto run = [&](std::vector<float> kls) {
        int steps = 0;
        std::size_t call = 0;
        IterationStats stats;
        detail::run_update(
            c, 8, 2, [] {},
            [&](Eigen::Index, Eigen::Index count) {
                detail::MinibatchOutcome r;
                r.approx_kl = call < kls.size() ? kls[call] : 0.0f;
                r.samples = count;
                ++call;
                return r;
            },
            [&] { ++steps; }, stats);
        return std::pair{steps, stats.epochs_run};
    };
    // no target: every minibatch steps, every epoch completes
    CHECK(run({0.5f, 0.5f}) == std::pair{12, 3});
    // 1.5 x 0.01 is the bound: 0.014 passes, 0.0151 stops epoch 2 before its second step
    c.target_kl = 0.01f;
    CHECK(run({0, 0, 0, 0.014f, 0, 0.0151f}) == std::pair{5, 1});
    // stopped in the first epoch: one step taken, no epoch completed
    CHECK(run({0, 0.02f}) == std::pair{1, 0});
}

TEST_CASE("ppo: with a tiny target_kl the first update stops after its first step") {
    // the first minibatch sees the collecting policy (approx_kl 0 up to float rounding, some
    // 1e-8 at most) and steps; the second sees the policy moved by a step of 0.01, whose
    // approx_kl exceeds 1.5e-6
    PpoConfig c = small_config();
    c.n_steps = 16;
    c.batch_size = 8;
    c.n_epochs = 4;
    c.learning_rate = 0.01f;
    c.target_kl = 1e-6f;
    Faults faults;
    Ppo<FaultyEnv> trainer(FaultyEnv{&faults}, c, 3);
    const Vector before = trainer.policy().actor().parameters();
    const IterationStats st = trainer.iterate();
    CHECK(st.epochs_run == 0);
    CHECK(trainer.policy().actor().parameters() != before);
    c.target_kl.reset();
    Ppo<FaultyEnv> free(FaultyEnv{&faults}, c, 3);
    CHECK(free.iterate().epochs_run == 4);
}
