// Adam over a flat vector: the folded gradient scale, team-independence, flush-to-zero.
#include <doctest/doctest.h>

#include "maskrl/adam.hpp"
#include "maskrl/detail/float_mode.hpp"
#include "maskrl/thread_team.hpp"
#include "random_data.hpp"

using namespace maskrl;
using testing::random_matrix;
using testing::random_vector;

TEST_CASE("adam: the gradient scale equals scaling the gradient, a team changes no bit") {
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
