#include <doctest/doctest.h>

#include "maskrl/gru.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/thread_team.hpp"
#include "random_data.hpp"

using namespace maskrl;
using testing::random_matrix;
using testing::random_vector;

namespace {

// Loss = sum(C .* out) for a fixed random C, so dL/d_out = C.
double loss_of(const Mlp& net, const Matrix& x, const Matrix& c) {
    MlpWorkspace ws;
    return (net.forward(x, ws).cast<double>().array() * c.cast<double>().array()).sum();
}

void check_gradients(Activation act) {
    Rng rng(3);
    Mlp net({5, 7, 6, 3}, act);
    net.init_orthogonal(rng, 1.3f, 0.7f);
    for (Eigen::Index i = 0; i < net.parameters().size(); ++i)
        net.parameters()(i) += 0.05f * static_cast<float>(rng.normal());  // nonzero biases
    Matrix x(5, 4), c(3, 4);
    for (Eigen::Index i = 0; i < x.size(); ++i) x(i) = static_cast<float>(rng.normal());
    for (Eigen::Index i = 0; i < c.size(); ++i) c(i) = static_cast<float>(rng.normal());
    MlpWorkspace ws;
    net.forward(x, ws);
    net.zero_gradients();
    net.backward(c, ws);
    const Vector analytic = net.gradients();
    const float h = 1e-2f;
    int checked = 0;
    for (Eigen::Index i = 0; i < net.parameters().size(); i += 3) {
        const float saved = net.parameters()(i);
        net.parameters()(i) = saved + h;
        const double up = loss_of(net, x, c);
        net.parameters()(i) = saved - h;
        const double down = loss_of(net, x, c);
        net.parameters()(i) = saved;
        const double numeric = (up - down) / (2 * h);
        CHECK(analytic(i) == doctest::Approx(numeric).epsilon(2e-2).scale(1.0));
        ++checked;
    }
    CHECK(checked > 20);
}

}  // namespace

TEST_CASE("mlp backward matches finite differences (tanh)") { check_gradients(Activation::tanh); }

TEST_CASE("mlp backward matches finite differences (relu)") { check_gradients(Activation::relu); }

TEST_CASE("mlp orthogonal initialisation: rows or columns orthonormal times the gain") {
    Rng rng(11);
    Mlp net({8, 16, 4}, Activation::relu);
    net.init_orthogonal(rng, 2.0f, 0.5f);
    const Matrix w0 = net.weight(0);  // 16 x 8: columns orthogonal
    const Matrix g0 = w0.transpose() * w0;
    CHECK((g0 - 4.0f * Matrix::Identity(8, 8)).cwiseAbs().maxCoeff() < 1e-4f);
    const Matrix w1 = net.weight(1);  // 4 x 16: rows orthogonal
    const Matrix g1 = w1 * w1.transpose();
    CHECK((g1 - 0.25f * Matrix::Identity(4, 4)).cwiseAbs().maxCoeff() < 1e-5f);
    CHECK(net.bias(0).isZero());
}

TEST_CASE("mlp forward: hand-computed two-layer network") {
    Mlp net({2, 2, 1}, Activation::relu);
    net.weight(0) << 1, -1, 2, 1;  // row-major fill: [[1,-1],[2,1]]
    net.bias(0) << 0.5f, -4.0f;
    net.weight(1) << 3, 5;
    net.bias(1) << 1;
    Matrix x(2, 2);
    x << 1, 2,   // sample 0 = (1, 3), sample 1 = (2, 0)
        3, 0;
    MlpWorkspace ws;
    const Matrix& y = net.forward(x, ws);
    // sample 0: h = relu(1-3+0.5, 2+3-4) = (0, 1) -> 3*0 + 5*1 + 1 = 6
    // sample 1: h = relu(2+0.5, 4-4) = (2.5, 0) -> 7.5 + 0 + 1 = 8.5
    CHECK(y(0, 0) == doctest::Approx(6.0));
    CHECK(y(0, 1) == doctest::Approx(8.5));
    CHECK_THROWS_AS(net.forward(Matrix::Zero(3, 1), ws), std::invalid_argument);
    CHECK_THROWS_AS(Mlp({4, 0, 2}, Activation::relu), std::invalid_argument);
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

TEST_CASE("mlp and gru: a network larger than this process may hold is refused by name") {
    // 2^22 x (2^24 + 1) weights: about 562 TB with their gradients, on any machine
    CHECK_THROWS_WITH_AS(Mlp({1 << 24, 1 << 22}, Activation::relu),
                         doctest::Contains("Mlp (dense 16777216 x 4194304 (relu)): 7.037e+13 "
                                           "parameters need 5.63e+05 GB with their gradients, "
                                           "more than the"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(Gru(1 << 24, 4096),
                         doctest::Contains("Gru of 16777216 inputs and 4096 units: 2.062e+11 "
                                           "parameters need"),
                         std::invalid_argument);
    // the bound itself: parameters and gradients, against the bytes given
    CHECK_NOTHROW(detail::check_network_memory("net", 1000, 4, 8000));
    CHECK_THROWS_WITH_AS(detail::check_network_memory("net", 1001, 4, 8000),
                         doctest::Contains("net: 1001 parameters need 8.01e-06 GB with their "
                                           "gradients, more than the 8e-06 GB this process "
                                           "may use"),
                         std::invalid_argument);
    CHECK(usable_memory_bytes() > 1e8);  // whatever the machine, more than 100 MB
}
