// Trains small fixed cases with every update path (one shard, learner threads, shards in one
// process, recurrent) and prints one JSON line per case: a hash of the parameters and Adam's
// state after training, and the last iteration's statistics as exact hex floats. Two builds
// whose trainers should compute the same bits print the same lines (compare the two outputs
// with diff); the figures themselves depend on the compiler and the CPU.
#include <cinttypes>
#include <cstdio>
#include <span>
#include <string>

#include "../tests/core/cartpole.hpp"
#include "maskrl/envs/cue_corridor.hpp"
#include "maskrl/envs/harvest.hpp"
#include "maskrl/envs/nav/nav_env.hpp"
#include "maskrl/envs/unit_commands.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/recurrent_ppo.hpp"

namespace {

using maskrl::Vector;

std::uint64_t hash_of(const Vector& v, std::uint64_t h) {
    return maskrl::fnv1a(std::span<const unsigned char>(
                             reinterpret_cast<const unsigned char*>(v.data()),
                             static_cast<std::size_t>(v.size()) * sizeof(float)),
                         h);
}

std::uint64_t hash_of(const maskrl::AdamState& s, std::uint64_t h) {
    return hash_of(s.second_moment, hash_of(s.first_moment, h));
}

void print(const char* name, std::uint64_t h, const maskrl::IterationStats& s) {
    std::printf("{\"case\": \"%s\", \"hash\": \"%016" PRIx64 "\", \"steps\": %lld, \"epochs\": %d, "
                "\"policy_loss\": \"%a\", \"value_loss\": \"%a\", \"entropy\": \"%a\", "
                "\"approx_kl\": \"%a\", \"clip_fraction\": \"%a\", \"explained_variance\": "
                "\"%a\", \"episodes\": %zu}\n",
                name, h, s.total_steps, s.epochs_run, static_cast<double>(s.policy_loss),
                static_cast<double>(s.value_loss), static_cast<double>(s.entropy),
                static_cast<double>(s.approx_kl), static_cast<double>(s.clip_fraction),
                static_cast<double>(s.explained_variance), s.episodes.size());
}

template <class E>
void mlp_case(const char* name, const E& env, maskrl::PpoConfig c, int iterations,
              maskrl::DataParallel parallel = {}) {
    maskrl::Ppo<E> trainer(env, c, 7, parallel);
    maskrl::IterationStats s;
    for (int i = 0; i < iterations; ++i) s = trainer.iterate();
    std::uint64_t h = hash_of(trainer.policy().actor().parameters(), 0xcbf29ce484222325ULL);
    h = hash_of(trainer.policy().critic().parameters(), h);
    h = hash_of(trainer.critic_optimizer(), hash_of(trainer.actor_optimizer(), h));
    print(name, h, s);
}

template <class E>
void gru_case(const char* name, const E& env, maskrl::PpoConfig c, maskrl::RecurrentConfig r,
              int iterations) {
    maskrl::RecurrentPpo<E> trainer(env, c, r, 7);
    maskrl::IterationStats s;
    for (int i = 0; i < iterations; ++i) s = trainer.iterate();
    std::uint64_t h = 0xcbf29ce484222325ULL;
    for (auto* net : {&trainer.policy().actor(), &trainer.policy().critic()}) {
        h = hash_of(net->gru().parameters(), h);
        h = hash_of(net->head().parameters(), h);
    }
    for (int part = 0; part < 4; ++part) h = hash_of(trainer.optimizer(part), h);
    print(name, h, s);
}

}  // namespace

int main() {
    using maskrl::PpoConfig;
    const PpoConfig small{.n_envs = 4, .n_steps = 64, .batch_size = 32, .n_epochs = 3};
    const maskrl::testing::CartPole cartpole;
    mlp_case("cartpole", cartpole, small, 3);
    PpoConfig threads = small;
    threads.learner_threads = 2;
    threads.env_threads = 2;
    mlp_case("cartpole-2-threads", cartpole, threads, 3);
    mlp_case("cartpole-2-shards", cartpole, small, 3, {.shards = 2});
    PpoConfig kl = small;
    kl.target_kl = 0.001f;
    kl.clip_range_vf = 0.2f;
    mlp_case("cartpole-target-kl", cartpole, kl, 3);
    mlp_case("cartpole-target-kl-2-shards", cartpole, kl, 3, {.shards = 2});
    const maskrl::envs::UnitCommands<maskrl::envs::UnitMasking::conditional> units;
    mlp_case("unit-commands", units, small, 3);
    mlp_case("unit-commands-2-shards", units, small, 3, {.shards = 2});
    PpoConfig nav{.n_envs = 2, .n_steps = 128, .batch_size = 64, .n_epochs = 2};
    nav.network = {{256, 128}, {256, 128}, maskrl::Activation::relu};
    const maskrl::envs::nav::NavEnv nav_env;
    mlp_case("nav", nav_env, nav, 2);
    nav.learner_threads = 2;
    mlp_case("nav-2-threads", nav_env, nav, 2);
    // the harvest task's paths: a conv trunk, normalised observations, naive masking and a
    // penalty for the actions its rules refuse
    PpoConfig grid{.n_envs = 2, .n_steps = 64, .batch_size = 32, .n_epochs = 2};
    grid.network = {{32}, {32}, maskrl::Activation::relu, {maskrl::ConvLayer::conv(8, 2)}};
    const maskrl::envs::Harvest harvest;
    mlp_case("harvest-conv", harvest, grid, 2);
    PpoConfig normalized = grid;
    normalized.normalize_observations = true;
    mlp_case("harvest-conv-normalized", harvest, normalized, 2);
    PpoConfig naive = grid;
    naive.naive_masking = true;
    mlp_case("harvest-conv-naive", harvest, naive, 2);
    PpoConfig penalty = grid;
    penalty.invalid_action_penalty = -0.1f;
    mlp_case("harvest-unmasked-penalty", maskrl::envs::Harvest({.masked = false}), penalty, 2);
    mlp_case("harvest-conv-normalized-2-shards", harvest, normalized, 2, {.shards = 2});
    const maskrl::RecurrentConfig gru{.hidden = 16, .sequence_length = 8};
    gru_case("cue-corridor-gru", maskrl::envs::CueCorridor(6), small, gru, 3);
    PpoConfig gru_kl = kl;
    gru_case("cue-corridor-gru-target-kl", maskrl::envs::CueCorridor(6), gru_kl, gru, 3);
    PpoConfig nav_gru{.n_envs = 2, .n_steps = 64, .batch_size = 32, .n_epochs = 2};
    gru_case("nav-gru", nav_env, nav_gru, gru, 2);
    return 0;
}
