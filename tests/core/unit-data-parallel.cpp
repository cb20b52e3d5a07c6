// Data-parallel PPO without MPI: shards in one process, and ranks that are threads
// (thread_reducer.hpp adds in rank order as maskrl::MpiReducer does). tests/mpi/ runs the same
// equivalence over MPI.

#include <doctest/doctest.h>

#include <cstring>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "invalid_action_env.hpp"
#include "maskrl/checkpoint.hpp"
#include "maskrl/data_parallel.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/training_state.hpp"
#include "thread_reducer.hpp"

using namespace maskrl;
using testing::InvalidActionEnv;

namespace {

/// The settings of each rank (per shard: n_envs copies per rank, batch_size samples).
PpoConfig rank_config(int n_envs) {
    return PpoConfig{.n_envs = n_envs, .n_steps = 32, .batch_size = 16, .n_epochs = 2,
                     .network = {{16}, {16}, Activation::tanh}};
}

const InvalidActionEnv env(ActionSpace::discrete(6), 3, 20);

/// Everything that decides the next update, as bytes: parameters, Adam's moments, counters.
std::string state_of(Ppo<InvalidActionEnv>& t) {
    CheckpointSections s;
    store_training(s, t);
    return s.at("actor") + s.at("critic") + s.at("adam.actor") + s.at("adam.critic") +
           s.at("progress");
}

/// Runs `ranks` trainers of `per_rank` copies each on threads over a ThreadReducer for
/// `iterations` updates; returns each rank's state and the episodes rank 0 saw.
std::vector<std::string> threaded_run(int ranks, int per_rank, int iterations,
                                      std::size_t* episodes = nullptr) {
    testing::ThreadGroup group(ranks);
    std::vector<std::string> states(static_cast<std::size_t>(ranks));
    std::vector<std::thread> threads;
    for (int r = 0; r < ranks; ++r)
        threads.emplace_back([&, r] {
            testing::ThreadReducer reducer(group, r);
            Ppo<InvalidActionEnv> t(env, rank_config(per_rank), 11, {.reducer = &reducer});
            std::size_t seen = 0;
            for (int i = 0; i < iterations; ++i) seen += t.iterate().episodes.size();
            if (r == 0 && episodes) *episodes = seen;
            states[static_cast<std::size_t>(r)] = state_of(t);
        });
    for (auto& th : threads) th.join();
    return states;
}

}  // namespace

TEST_CASE("data parallel: 2 ranks equal 1 process of 2 shards, bit for bit") {
    std::size_t rank_episodes = 0;
    const auto ranks = threaded_run(2, 2, 4, &rank_episodes);
    CHECK(ranks[0] == ranks[1]);  // every rank holds the same parameters
    Ppo<InvalidActionEnv> one(env, rank_config(4), 11, {.shards = 2});
    std::size_t one_episodes = 0;
    for (int i = 0; i < 4; ++i) one_episodes += one.iterate().episodes.size();
    CHECK(one.total_steps() == 4 * 32 * 4);
    CHECK(state_of(one) == ranks[0]);
    // rank 0 sees every rank's finished episodes
    CHECK(rank_episodes == one_episodes);
    CHECK(one_episodes == 4 * (4 * 32 / 20));  // 4 copies, 6 episodes of 20 steps each
}

TEST_CASE("data parallel: 3 ranks equal 1 process of 3 shards, shards change the run") {
    const auto ranks = threaded_run(3, 1, 3);
    Ppo<InvalidActionEnv> three(env, rank_config(3), 11, {.shards = 3});
    for (int i = 0; i < 3; ++i) three.iterate();
    CHECK(state_of(three) == ranks[0]);
    CHECK(ranks[1] == ranks[0]);
    CHECK(ranks[2] == ranks[0]);
    // one shard of 3 copies is a different run (one generator, minibatches of 16, not 48)
    Ppo<InvalidActionEnv> plain(env, rank_config(3), 11);
    for (int i = 0; i < 3; ++i) plain.iterate();
    CHECK(state_of(plain) != state_of(three));
}

TEST_CASE("data parallel: a sharded run resumed from its checkpoint ends as one uninterrupted") {
    Ppo<InvalidActionEnv> whole(env, rank_config(4), 5, {.shards = 2});
    for (int i = 0; i < 4; ++i) whole.iterate();
    Ppo<InvalidActionEnv> first(env, rank_config(4), 5, {.shards = 2});
    for (int i = 0; i < 2; ++i) first.iterate();
    CheckpointSections saved;
    store_training(saved, first);
    CHECK(saved.count("rng.shards") == 1);
    CHECK(saved.count("data_parallel") == 1);
    Ppo<InvalidActionEnv> second(env, rank_config(4), 99, {.shards = 2});
    restore_training(saved, "run.mrl", second);
    // the copies restart their episodes: as maskrl-nav does at a stage end, reset both runs
    second.envs().reset();
    Ppo<InvalidActionEnv> whole_reset(env, rank_config(4), 5, {.shards = 2});
    for (int i = 0; i < 2; ++i) whole_reset.iterate();
    whole_reset.envs().reset();
    for (int i = 0; i < 2; ++i) {
        second.iterate();
        whole_reset.iterate();
    }
    CHECK(state_of(second) == state_of(whole_reset));
    // a checkpoint of another shard count is refused, naming both counts
    Ppo<InvalidActionEnv> other(env, rank_config(4), 5);
    CHECK_THROWS_WITH_AS(restore_training(saved, "run.mrl", other),
                         doctest::Contains("saved by a run of 1 rank(s) of 2 shard(s) each; this "
                                           "run has 1 of 1"),
                         CheckpointError);
}

TEST_CASE("data parallel: ranks whose parameters differ stop with the checksums") {
    testing::ThreadGroup group(2);
    std::vector<std::string> errors(2);
    std::vector<std::thread> threads;
    for (int r = 0; r < 2; ++r)
        threads.emplace_back([&, r] {
            testing::ThreadReducer reducer(group, r);
            Ppo<InvalidActionEnv> t(env, rank_config(2), 11,
                                    {.reducer = &reducer, .check_every = 1});
            if (r == 1) t.policy().actor().parameters()(0) += 1.0f;  // a rank gone astray
            try {
                t.iterate();
            } catch (const DataParallelError& e) {
                errors[static_cast<std::size_t>(r)] = e.what();
            }
        });
    for (auto& th : threads) th.join();
    for (const auto& e : errors) {
        CHECK(e.find("PPO update 1: the ranks' parameters differ (checksums: rank 0 ") !=
              std::string::npos);
        CHECK(e.find(", rank 1 ") != std::string::npos);
    }
    CHECK(errors[0] == errors[1]);
}

TEST_CASE("data parallel: settings that cannot work are refused") {
    CHECK_THROWS_WITH_AS(Ppo<InvalidActionEnv>(env, rank_config(3), 1, {.shards = 2}),
                         "DataParallel.shards = 2 does not divide n_envs = 3",
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(Ppo<InvalidActionEnv>(env, rank_config(2), 1, {.shards = 0}),
                         "DataParallel.shards = 0, expected 1 to 1024", std::invalid_argument);
    CHECK_THROWS_WITH_AS(Ppo<InvalidActionEnv>(env, rank_config(2), 1, {.check_every = -1}),
                         "DataParallel.check_every = -1, expected >= 0", std::invalid_argument);
    // a shard's minibatch comes from its own block (32 steps x 2 copies here), as a rank's
    // from its rollout: a larger batch_size, which one process of 4 copies would take, is
    // refused rather than cut to the block
    PpoConfig large = rank_config(4);
    large.batch_size = 96;
    CHECK_THROWS_WITH_AS(Ppo<InvalidActionEnv>(env, large, 1, {.shards = 2}),
                         doctest::Contains("PpoConfig.batch_size = 96 with 2 shards: each "
                                           "shard's minibatch is batch_size samples of its own "
                                           "n_steps x n_envs / shards = 64"),
                         std::invalid_argument);
    large.batch_size = 64;
    CHECK_NOTHROW(Ppo<InvalidActionEnv>(env, large, 1, {.shards = 2}));
    // observation statistics are one process's: refused over ranks (before any collective
    // call, so one rank alone can be built here), kept with shards in one process
    PpoConfig normalized = rank_config(2);
    normalized.normalize_observations = true;
    testing::ThreadGroup group(2);
    testing::ThreadReducer reducer(group, 0);
    CHECK_THROWS_WITH_AS(Ppo<InvalidActionEnv>(env, normalized, 1, {.reducer = &reducer}),
                         doctest::Contains("PpoConfig.normalize_observations with 2 ranks"),
                         std::invalid_argument);
    CHECK_NOTHROW(Ppo<InvalidActionEnv>(env, normalized, 1, {.shards = 2}));
}
