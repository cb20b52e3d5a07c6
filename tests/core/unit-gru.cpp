// The GRU layer (maskrl/gru.hpp): gradients against finite differences, restarts, shapes and
// initialisation.

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "maskrl/gru.hpp"
#include "maskrl/random.hpp"

using namespace maskrl;

namespace {

using GruD = BasicGru<double>;
using MatrixD = MatrixOf<double>;

MatrixD gru_random_matrix(Eigen::Index rows, Eigen::Index cols, Rng& rng) {
    MatrixD m(rows, cols);
    for (Eigen::Index j = 0; j < cols; ++j)
        for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = rng.normal();
    return m;
}

// 3 inputs, 4 units, 2 sequences of 5 steps; sequence 1 restarts at step 3
const std::vector<std::uint8_t> starts{1, 1, 0, 0, 0, 0, 0, 1, 0, 0};

}  // namespace

TEST_CASE("gru: the gradients of parameters and inputs match finite differences") {
    Rng rng(3);
    GruD gru(3, 4);
    gru.init_orthogonal(rng);
    for (Eigen::Index i = 0; i < gru.parameters().size(); ++i)
        gru.parameters()(i) += 0.3 * rng.normal();  // biases and all, away from the symmetric start
    MatrixD input = gru_random_matrix(3, 10, rng);
    const MatrixD initial = gru_random_matrix(4, 2, rng);
    const MatrixD weights = gru_random_matrix(4, 10, rng);  // loss = sum(weights .* outputs)
    BasicGruWorkspace<double> ws;
    const auto loss = [&] { return gru.forward(input, starts, initial, ws).cwiseProduct(weights).sum(); };
    (void)loss();
    gru.backward(weights, starts, input, ws, true);
    const VectorOf<double> analytic = gru.gradients();
    const MatrixD d_input = ws.d_input;
    const double h = 1e-6;
    double worst = 0;
    for (Eigen::Index i = 0; i < gru.parameters().size(); ++i) {
        const double keep = gru.parameters()(i);
        gru.parameters()(i) = keep + h;
        const double up = loss();
        gru.parameters()(i) = keep - h;
        const double down = loss();
        gru.parameters()(i) = keep;
        const double numeric = (up - down) / (2 * h);
        worst = std::max(worst, std::abs(numeric - analytic(i)) / std::max(1.0, std::abs(numeric)));
    }
    CHECK(worst < 1e-7);
    worst = 0;
    for (Eigen::Index j = 0; j < input.cols(); ++j)
        for (Eigen::Index i = 0; i < input.rows(); ++i) {
            const double keep = input(i, j);
            input(i, j) = keep + h;
            const double up = loss();
            input(i, j) = keep - h;
            const double down = loss();
            input(i, j) = keep;
            worst = std::max(worst, std::abs((up - down) / (2 * h) - d_input(i, j)));
        }
    CHECK(worst < 1e-7);
    // accumulate mode adds a second pass's gradient to the first
    (void)loss();
    gru.backward(weights, starts, input, ws, false);
    CHECK((gru.gradients() - 2 * analytic).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("gru: a restart forgets the state before it") {
    Rng rng(5);
    GruD gru(3, 4);
    gru.init_orthogonal(rng);
    const MatrixD input = gru_random_matrix(3, 10, rng);
    const MatrixD initial = gru_random_matrix(4, 2, rng);
    BasicGruWorkspace<double> ws, alone;
    const MatrixD out = gru.forward(input, starts, initial, ws);
    // sequence 1 from step 3 on, run alone from a zero state: the same states
    MatrixD tail(3, 2);
    tail << input.col(7), input.col(9);
    const std::vector<std::uint8_t> fresh{1, 0};
    const MatrixD again = gru.forward(tail, fresh, MatrixD::Random(4, 1), alone);
    CHECK((again.col(0) - out.col(7)).cwiseAbs().maxCoeff() < 1e-15);
    CHECK((again.col(1) - out.col(9)).cwiseAbs().maxCoeff() < 1e-15);
    // without the restart flag the initial state matters
    const std::vector<std::uint8_t> none(10, 0);
    CHECK((gru.forward(input, none, initial, ws).col(1) - out.col(1)).cwiseAbs().maxCoeff() > 1e-3);
}

TEST_CASE("gru: orthogonal recurrent weights, zero biases, and shapes checked") {
    Rng rng(1);
    Gru gru(5, 8);
    gru.init_orthogonal(rng);
    for (int k = 0; k < 3; ++k) {
        const MatrixOf<float> w = gru.hidden_weights().middleRows(k * 8, 8);
        CHECK((w.transpose() * w - MatrixOf<float>::Identity(8, 8)).cwiseAbs().maxCoeff() < 1e-5f);
    }
    CHECK(gru.input_bias().isZero());
    CHECK(gru.hidden_bias().isZero());
    CHECK(gru.parameters().size() == 3 * 8 * 5 + 3 * 8 * 8 + 2 * 3 * 8);
    GruWorkspace ws;
    const std::vector<std::uint8_t> flags(6, 0);
    CHECK_THROWS_AS(gru.forward(MatrixOf<float>::Zero(4, 6), flags, MatrixOf<float>::Zero(8, 2), ws),
                    std::invalid_argument);
    CHECK_THROWS_AS(gru.forward(MatrixOf<float>::Zero(5, 6), flags, MatrixOf<float>::Zero(8, 4), ws),
                    std::invalid_argument);
    CHECK_THROWS_AS(Gru(0, 3), std::invalid_argument);
}
