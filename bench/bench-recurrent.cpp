// The GRU layer against an MLP layer of the same width, and recurrent PPO against PPO: 16 sequences of 32 steps (512 samples)
// of the navigation observation into 64 units. Divide by 512 for the cost per sample.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <catch2/catch.hpp>

#include <cstdint>
#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/gru.hpp>
#include <maskrl/mlp.hpp>
#include <maskrl/ppo.hpp>
#include <maskrl/random.hpp>
#include <maskrl/recurrent_ppo.hpp>

#include "nav_configs.hpp"
#include <vector>

#include "bench_data.hpp"

using namespace maskrl;

namespace {

constexpr int sequences = 16, steps = 32, inputs = 48, width = 64;

using bench_data::random_matrix;

// an episode start every 100 samples or so, as in a rollout
std::vector<std::uint8_t> restarts() {
    std::vector<std::uint8_t> s(sequences * steps, 0);
    for (std::size_t i = 0; i < s.size(); i += 97) s[i] = 1;
    return s;
}

/// The GRU case: the layer, its inputs, initial state and restarts.
struct GruCase {
    Gru gru{inputs, width};
    Matrix x = random_matrix(inputs, sequences * steps, 2);
    Matrix h0 = Matrix::Zero(width, sequences);
    std::vector<std::uint8_t> starts = restarts();
    GruWorkspace ws;
    GruCase() {
        Rng rng(1);
        gru.init_orthogonal(rng);
    }
};

}  // namespace

TEST_CASE("recurrent/forward") {
    GruCase c;
    BENCHMARK("recurrent/forward") { return c.gru.forward(c.x, c.starts, c.h0, c.ws)(0, 0); };
}

TEST_CASE("recurrent/backward") {
    GruCase c;
    const Matrix d_out = random_matrix(width, sequences * steps, 3);
    c.gru.forward(c.x, c.starts, c.h0, c.ws);
    BENCHMARK("recurrent/backward") {
        c.gru.backward(d_out, c.starts, c.x, c.ws, true);
        return c.gru.gradients()(0);
    };
}

TEST_CASE("recurrent/mlp-forward-same-width") {
    Mlp net({inputs, width}, Activation::tanh);
    Rng rng(1);
    net.init_orthogonal(rng, 1.0f, 1.0f);
    const Matrix x = random_matrix(inputs, sequences * steps, 2);
    MlpWorkspace ws;
    BENCHMARK("recurrent/mlp-forward-same-width") { return net.forward(x, ws)(0, 0); };
}

TEST_CASE("recurrent/mlp-backward-same-width") {
    Mlp net({inputs, width}, Activation::tanh);
    Rng rng(1);
    net.init_orthogonal(rng, 1.0f, 1.0f);
    const Matrix x = random_matrix(inputs, sequences * steps, 2);
    const Matrix d_out = random_matrix(width, sequences * steps, 3);
    MlpWorkspace ws;
    net.forward(x, ws);
    BENCHMARK("recurrent/mlp-backward-same-width") {
        net.backward(d_out, ws);
        return net.gradients()(0);
    };
}

// Whole training iterations on the navigation task with recurrent masked PPO against Maskable
// PPO at the same settings (the paper's: one copy, 2 048 steps, minibatch 64, 10 epochs;
// [64, 64] heads, the advanced mask): the GRU of 64 units in front of both heads, sequences of
// 16 steps (4 to a minibatch). Its MLP counterpart is ppo/train/small (bench-ppo.cpp).
TEST_CASE("ppo/train/gru-small") {
    RecurrentPpo<envs::nav::NavEnv> trainer(hardest_stage(), update_config(false),
                                            {.hidden = 64, .sequence_length = 16}, 4);
    BENCHMARK("ppo/train/gru-small") { return trainer.iterate().total_steps; };
}

// The same pair at the shape of the robot's recipe (docs/RESULTS.md): the quick preset's 16
// copies of 512 steps, minibatches of 1 024 (64 sequences of 16), 4 epochs, [256, 256] heads.
namespace {

PpoConfig recipe_config() { return quick_preset_config({{256, 256}, {256, 256}, Activation::tanh}); }

}  // namespace

TEST_CASE("ppo/train/gru-recipe") {
    RecurrentPpo<envs::nav::NavEnv> trainer(hardest_stage(), recipe_config(),
                                            {.hidden = 64, .sequence_length = 16}, 4);
    BENCHMARK("ppo/train/gru-recipe") { return trainer.iterate().total_steps; };
}

TEST_CASE("ppo/train/mlp-recipe") {
    Ppo<envs::nav::NavEnv> trainer(hardest_stage(), recipe_config(), 4);
    BENCHMARK("ppo/train/mlp-recipe") { return trainer.iterate().total_steps; };
}
