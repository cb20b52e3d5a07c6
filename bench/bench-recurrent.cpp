// The GRU layer against an MLP layer of the same width: 16 sequences of 32 steps (512 samples)
// of the navigation observation into 64 units. Divide by 512 for the cost per sample.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <catch2/catch.hpp>

#include <cstdint>
#include <maskrl/gru.hpp>
#include <maskrl/mlp.hpp>
#include <maskrl/random.hpp>
#include <vector>

using namespace maskrl;

namespace {

constexpr int sequences = 16, steps = 32, inputs = 48, width = 64;

Matrix random_matrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
    Rng rng(seed);
    Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = static_cast<float>(rng.normal());
    return m;
}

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
