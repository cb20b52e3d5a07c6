// Data-parallel PPO over MPI (maskrl/mpi.hpp), on 2 or more ranks: the ranks' run equals one
// process of as many shards, bit for bit; a rank gone astray is caught; checkpoints keep every
// rank's generators.

#include <doctest/doctest.h>

#include <maskrl/checkpoint.hpp>
#include <maskrl/mpi.hpp>
#include <maskrl/ppo.hpp>
#include <maskrl/training_state.hpp>
#include <string>
#include <vector>

#include "../core/invalid_action_env.hpp"

using namespace maskrl;
using testing::InvalidActionEnv;

namespace {

const InvalidActionEnv env(ActionSpace::discrete(6), 3, 20);

PpoConfig rank_config(int n_envs) {
    return PpoConfig{.n_envs = n_envs, .n_steps = 32, .batch_size = 16, .n_epochs = 2,
                     .network = {{16}, {16}, Activation::tanh}};
}

std::string state_of(Ppo<InvalidActionEnv>& t) {
    CheckpointSections s;
    store_training(s, t);
    return s.at("actor") + s.at("critic") + s.at("adam.actor") + s.at("adam.critic") +
           s.at("progress");
}

/// Whether every rank holds the same `text`.
bool same_on_every_rank(MpiReducer& ranks, const std::string& text) {
    const auto all = ranks.all_gather(std::span<const unsigned char>(
        reinterpret_cast<const unsigned char*>(text.data()), text.size()));
    for (const auto& part : all)
        if (part != all[0]) return false;
    return true;
}

}  // namespace

TEST_CASE("mpi: the ranks' training equals one process of as many shards, bit for bit") {
    MpiReducer ranks;
    REQUIRE(ranks.size() >= 2);
    Ppo<InvalidActionEnv> mine(env, rank_config(2), 11, {.reducer = &ranks, .check_every = 1});
    std::size_t episodes = 0;
    for (int i = 0; i < 4; ++i) episodes += mine.iterate().episodes.size();
    CHECK(mine.total_steps() == 4LL * 32 * 2 * ranks.size());
    CHECK(same_on_every_rank(ranks, state_of(mine)));
    // the reference: one process (each rank computes it alone) whose minibatches are the union
    // of the ranks' minibatches, its gradient the sum of their parts in rank order
    Ppo<InvalidActionEnv> one(env, rank_config(2 * ranks.size()), 11, {.shards = ranks.size()});
    std::size_t one_episodes = 0;
    for (int i = 0; i < 4; ++i) one_episodes += one.iterate().episodes.size();
    CHECK(state_of(one) == state_of(mine));
    CHECK(episodes == one_episodes);  // every rank sees every rank's episodes
}

TEST_CASE("mpi: a sum adds the ranks' values in rank order, the same bits on every rank") {
    MpiReducer ranks;
    // 1 + 2^-24 + 2^-24 ... is order-dependent in float: rank order is what is asked for
    std::vector<float> v{ranks.rank() == 0 ? 1.0f : 0x1p-24f, static_cast<float>(ranks.rank())};
    ranks.sum(v);
    float expected = 1.0f;
    for (int r = 1; r < ranks.size(); ++r) expected += 0x1p-24f;
    CHECK(v[0] == expected);
    CHECK(v[1] == static_cast<float>(ranks.size() * (ranks.size() - 1) / 2));
    std::vector<double> big(3 << 20, 1.0);  // more than one message's worth is fine too
    ranks.sum(big);
    CHECK(big.front() == ranks.size());
    CHECK(big.back() == ranks.size());
}

TEST_CASE("mpi: ranks whose parameters differ stop, each with every rank's checksum") {
    MpiReducer ranks;
    Ppo<InvalidActionEnv> t(env, rank_config(2), 11, {.reducer = &ranks, .check_every = 1});
    if (ranks.rank() == 1) t.policy().critic().parameters()(3) *= 2.0f;
    std::string error;
    try {
        t.iterate();
    } catch (const DataParallelError& e) {
        error = e.what();
    }
    CHECK(error.find("the ranks' parameters differ (checksums: rank 0 ") != std::string::npos);
    CHECK(same_on_every_rank(ranks, error));
}

TEST_CASE("mpi: a checkpoint keeps every rank's generators and resumes only on as many ranks") {
    MpiReducer ranks;
    Ppo<InvalidActionEnv> first(env, rank_config(2), 7, {.reducer = &ranks});
    first.iterate();
    CheckpointSections saved;
    store_training(saved, first);  // collective
    CHECK(saved.count("rng.rank1") == 1);
    CHECK(same_on_every_rank(ranks, saved.at("rng") + saved.at("rng.rank1")));
    Ppo<InvalidActionEnv> resumed(env, rank_config(2), 99, {.reducer = &ranks});
    restore_training(saved, "run.mrl", resumed);
    first.envs().reset();  // both continue from reset copies, as at a stage end
    resumed.envs().reset();
    first.iterate();
    resumed.iterate();
    CHECK(state_of(resumed) == state_of(first));
    Ppo<InvalidActionEnv> alone(env, rank_config(2), 7);
    const std::string expected = "saved by a run of " + std::to_string(ranks.size()) +
                                 " rank(s) of 1 shard(s) each; this run has 1 of 1";
    CHECK_THROWS_WITH_AS(restore_training(saved, "run.mrl", alone),
                         doctest::Contains(expected.c_str()), CheckpointError);
}
