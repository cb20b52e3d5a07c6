// ThreadTeam, the threaded network and optimiser passes, and the flush-to-zero guard: every
// result computed with a team must be the same bits as without one.
#include <doctest/doctest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "cartpole.hpp"
#include "maskrl/adam.hpp"
#include "maskrl/float_mode.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/thread_team.hpp"

using namespace maskrl;

namespace {

Matrix random_matrix(Eigen::Index rows, Eigen::Index cols, Rng& rng) {
    Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = static_cast<float>(rng.normal());
    return m;
}

Vector random_vector(Eigen::Index n, Rng& rng, float scale = 1.0f) {
    Vector v(n);
    for (Eigen::Index i = 0; i < n; ++i) v(i) = scale * static_cast<float>(rng.normal());
    return v;
}

}  // namespace

TEST_CASE("thread team: every chunk runs exactly once, on any team size") {
    for (int threads : {1, 2, 3, 4}) {
        ThreadTeam team(threads);
        CHECK(team.size() == threads);
        for (int chunks : {0, 1, 2, 5, 64, 1000}) {
            std::vector<std::atomic<int>> hits(static_cast<std::size_t>(chunks));
            for (int round = 0; round < 3; ++round)
                team.parallel_for(chunks, [&](int c) { hits[static_cast<std::size_t>(c)]++; });
            for (auto& h : hits) CHECK(h.load() == 3);
        }
    }
}

TEST_CASE("thread team: an exception in a chunk reaches the caller and the team keeps working") {
    ThreadTeam team(2);
    // chunk 7 lies in the second thread's share
    CHECK_THROWS_WITH_AS(team.parallel_for(8,
                                           [](int c) {
                                               if (c == 7) throw std::runtime_error("chunk 7");
                                           }),
                         "chunk 7", std::runtime_error);
    std::atomic<int> sum = 0;
    team.parallel_for(8, [&](int c) { sum += c; });
    CHECK(sum.load() == 28);
    CHECK_THROWS_AS(ThreadTeam(0), std::invalid_argument);
    CHECK_THROWS_AS(ThreadTeam(257), std::invalid_argument);
}

TEST_CASE("chunk_count: powers of two, from the work alone") {
    CHECK(chunk_count(0) == 1);
    CHECK(chunk_count((1 << 21) - 1) == 1);
    CHECK(chunk_count(1 << 21) == 2);
    CHECK(chunk_count(1 << 22) == 4);
    CHECK(chunk_count(1e12) == 8);
    CHECK(chunk_count(1e12, 1 << 20, 64) == 64);
}

TEST_CASE("mlp: forward and backward with a team give the same bits as without") {
    Rng rng(11);
    // wide enough that every layer is split into several blocks
    Mlp net({48, 1024, 512, 256, 5}, Activation::relu);
    net.init_orthogonal(rng, std::sqrt(2.0f), 0.5f);
    net.parameters() += random_vector(net.parameters().size(), rng, 0.01f);
    const Matrix x = random_matrix(48, 64, rng), d = random_matrix(5, 64, rng);

    MlpWorkspace serial;
    const Matrix out_serial = net.forward(x, serial);
    net.backward(d, serial, GradientMode::overwrite);
    const Vector grad_serial = net.gradients();

    for (int threads : {2, 3}) {
        ThreadTeam team(threads);
        MlpWorkspace ws;
        ws.team = &team;
        CHECK(net.forward(x, ws) == out_serial);
        net.gradients().setConstant(7.0f);  // overwrite must not read what was there
        net.backward(d, ws, GradientMode::overwrite);
        CHECK(net.gradients() == grad_serial);
        // the norm the backward pass took block by block: team-independent, and the plain
        // norm up to float rounding
        CHECK(net.gradient_squared_norm(ws) == net.gradient_squared_norm(serial));
        CHECK(net.gradient_squared_norm(ws) ==
              doctest::Approx(grad_serial.cast<double>().squaredNorm()).epsilon(1e-5));
        net.backward(d, ws, GradientMode::accumulate);
        CHECK(net.gradients().isApprox(2.0f * grad_serial));
        CHECK_THROWS_AS(net.gradient_squared_norm(ws), std::logic_error);
    }
}

TEST_CASE("mlp: backward refuses an output gradient of the wrong shape") {
    Mlp net({3, 4, 2}, Activation::tanh);
    MlpWorkspace ws;
    net.forward(Matrix::Zero(3, 5), ws);
    CHECK_THROWS_AS(net.backward(Matrix::Zero(2, 4), ws), std::invalid_argument);
    CHECK_THROWS_AS(net.backward(Matrix::Zero(3, 5), ws), std::invalid_argument);
    MlpWorkspace fresh;
    CHECK_THROWS_AS(net.backward(Matrix::Zero(2, 5), fresh), std::invalid_argument);
}

TEST_CASE("adam: the gradient scale equals scaling the gradient; a team changes no bit") {
    Rng rng(12);
    const Eigen::Index n = 3 * optimiser_chunk + 123;  // several chunks and a ragged end
    const Vector p0 = random_vector(n, rng), g = random_vector(n, rng, 0.1f);
    const AdamConfig config{.eps = 1e-5f};
    const float scale = 0.37f;

    AdamState scaled_state, plain_state, team_state;
    for (AdamState* s : {&scaled_state, &plain_state, &team_state}) s->reset(n);
    Vector scaled = p0, plain = p0, teamed = p0;
    const Vector g_scaled = scale * g;
    ThreadTeam team(2);
    for (int step = 0; step < 3; ++step) {
        adam_step(scaled, g, scaled_state, 1e-3f, config, scale);
        adam_step(plain, g_scaled, plain_state, 1e-3f, config);
        adam_step(teamed, g, team_state, 1e-3f, config, scale, &team);
    }
    CHECK(teamed == scaled);
    CHECK(team_state.first_moment == scaled_state.first_moment);
    // the scale multiplies the gradient first, exactly as scaling it beforehand
    CHECK(scaled == plain);
    CHECK(scaled_state.second_moment == plain_state.second_moment);
    CHECK(scaled_state.steps == 3);

    // squared_norm: chunked, team-independent, equal to the plain norm up to rounding
    const double serial_norm = squared_norm(g);
    CHECK(squared_norm(g, &team) == serial_norm);
    CHECK(serial_norm == doctest::Approx(g.cast<double>().squaredNorm()).epsilon(1e-6));
}

TEST_CASE("adam: a clipped huge gradient keeps its second moment under flush-to-zero") {
    // A gradient norm of about 1e17 clipped to 0.5 gives a scale near 1e-18: its square
    // underflows float, but the scaled gradient itself does not.
    const FlushDenormals flush;
    const Eigen::Index n = 1000;
    Vector g(n), p = Vector::Zero(n);
    for (Eigen::Index i = 0; i < n; ++i) g(i) = i % 2 ? 1e16f : -1e16f;
    const float scale = 0.5f / static_cast<float>(g.cast<double>().norm());
    AdamState state;
    state.reset(n);
    adam_step(p, g, state, 3e-4f, AdamConfig{.eps = 1e-5f}, scale);
    CHECK(state.second_moment.minCoeff() > 0.0f);
    // the first Adam step moves every parameter by about the learning rate, no more
    CHECK(p.cwiseAbs().maxCoeff() == doctest::Approx(3e-4).epsilon(0.01));
}

TEST_CASE("thread team: a second job while one runs is refused, not run wrong") {
    ThreadTeam team(2);
    CHECK_THROWS_AS(team.parallel_for(2, [&](int) { team.parallel_for(2, [](int) {}); }),
                    std::logic_error);
    std::atomic<int> sum = 0;
    team.parallel_for(4, [&](int c) { sum += c; });  // still usable afterwards
    CHECK(sum.load() == 6);
}

TEST_CASE("ppo: matmul_threads changes no bit of the trained parameters") {
    auto train = [](int threads) {
        PpoConfig config{.n_envs = 2, .n_steps = 128, .batch_size = 64, .n_epochs = 2};
        config.network = {{256, 128}, {512, 256}, Activation::relu};  // big enough to split
        config.matmul_threads = threads;
        Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 21);
        for (int i = 0; i < 3; ++i) trainer.iterate();
        return std::pair(Vector(trainer.policy().actor().parameters()),
                         Vector(trainer.policy().critic().parameters()));
    };
    const auto one = train(1), two = train(2), three = train(3);
    CHECK(one.first == two.first);
    CHECK(one.second == two.second);
    CHECK(one.first == three.first);
    CHECK(one.second == three.second);
}

#if MASKRL_HAS_MXCSR
TEST_CASE("FlushDenormals: denormal results become zero inside the scope, not after") {
    volatile float tiny = std::numeric_limits<float>::min();  // smallest normal float
    volatile float half = 0.5f;
    const unsigned before = float_mode();
    {
        const FlushDenormals flush;
        CHECK(tiny * half == 0.0f);
        // the team's workers compute under the caller's mode
        ThreadTeam team(2);
        std::vector<float> out(2, 1.0f);
        team.parallel_for(2, [&](int c) { out[static_cast<std::size_t>(c)] = tiny * half; });
        CHECK(out[0] == 0.0f);
        CHECK(out[1] == 0.0f);
    }
    CHECK(float_mode() == before);
    CHECK(tiny * half > 0.0f);
    {
        const FlushDenormals off(false);
        CHECK(tiny * half > 0.0f);
    }
}
#endif
