#pragma once
/// \file
/// A gated recurrent unit (GRU) layer over sequences, on a flat parameter vector as Mlp keeps
/// its own (so Adam, checkpoints and gradient clipping treat it as any network), with
/// backpropagation through time and orthogonal initialisation.
///
/// For input x_t and the previous hidden state h (zero where an episode starts), with gates in
/// the order r, z, n (PyTorch's):
///
///     r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
///     z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
///     n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
///     h' = (1 - z) * n + z * h
///
/// Sequences are time-major: column t * batch + b of an input or output is step t of sequence b.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/matrix.hpp"
#include "maskrl/detail/memory.hpp"
#include "maskrl/detail/orthogonal.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// What a GRU's forward pass keeps for its backward pass.
template <class T>
struct BasicGruWorkspace {
    using Matrix = MatrixOf<T>;
    Matrix outputs;   ///< hidden x (steps * batch): h_t
    Matrix previous;  ///< hidden x (steps * batch): h_{t-1}, zero where a sequence restarts
    Matrix gates;     ///< 3 hidden x (steps * batch): r, z, n
    Matrix hidden_n;  ///< hidden x (steps * batch): W_hn h + b_hn
    Matrix d_input;   ///< inputs x (steps * batch): the loss's gradient for the inputs
    int batch = 0;
};

/// A GRU layer from `inputs` to `hidden` units computing in `T`.
template <class T>
class BasicGru {
  public:
    using Scalar = T;
    using Matrix = MatrixOf<T>;
    using Vector = VectorOf<T>;
    using Workspace = BasicGruWorkspace<T>;

    BasicGru(int inputs, int hidden) : inputs_(inputs), hidden_(hidden) {
        if (inputs < 1 || hidden < 1)
            throw std::invalid_argument("Gru: " + std::to_string(inputs) + " inputs and " +
                                        std::to_string(hidden) + " hidden units, expected >= 1");
        const Eigen::Index g = 3 * static_cast<Eigen::Index>(hidden);
        detail::check_network_memory("Gru of " + std::to_string(inputs) + " inputs and " +
                                         std::to_string(hidden) + " units",
                                     static_cast<double>(g * inputs + g * hidden + 2 * g),
                                     sizeof(T));
        parameters_.setZero(g * inputs + g * hidden + 2 * g);
        gradients_.setZero(parameters_.size());
    }

    int input_size() const { return inputs_; }
    int hidden_size() const { return hidden_; }
    /// Every parameter, flat: W_i (3 hidden x inputs, column-major, rows r, z, n), W_h
    /// (3 hidden x hidden), b_i (3 hidden), b_h (3 hidden).
    Vector& parameters() { return parameters_; }
    const Vector& parameters() const { return parameters_; }
    /// The gradient accumulator, in the layout of parameters().
    Vector& gradients() { return gradients_; }
    const Vector& gradients() const { return gradients_; }

    Eigen::Map<Matrix> input_weights() { return {parameters_.data(), gates(), inputs_}; }
    Eigen::Map<const Matrix> input_weights() const {
        return {parameters_.data(), gates(), inputs_};
    }
    Eigen::Map<Matrix> hidden_weights() { return {parameters_.data() + hw(), gates(), hidden_}; }
    Eigen::Map<const Matrix> hidden_weights() const {
        return {parameters_.data() + hw(), gates(), hidden_};
    }
    Eigen::Map<Vector> input_bias() { return {parameters_.data() + ib(), gates()}; }
    Eigen::Map<const Vector> input_bias() const { return {parameters_.data() + ib(), gates()}; }
    Eigen::Map<Vector> hidden_bias() { return {parameters_.data() + hb(), gates()}; }
    Eigen::Map<const Vector> hidden_bias() const { return {parameters_.data() + hb(), gates()}; }

    /// Orthogonal initialisation: each gate's input and hidden weights a random orthogonal
    /// matrix (the recurrent ones keep the state's norm at the start), biases zero.
    void init_orthogonal(Rng& rng);

    /// Runs `batch` sequences over `input` (inputs x steps * batch, time-major) from the
    /// hidden states `initial` (hidden x batch). `starts[t * batch + b]` says that sequence b
    /// restarts at step t (an episode start: the state before it is taken as zero). Returns the
    /// hidden states (hidden x steps * batch), valid until the next call on `ws`.
    const Matrix& forward(const Eigen::Ref<const Matrix>& input, std::span<const std::uint8_t> starts,
                          const Eigen::Ref<const Matrix>& initial, Workspace& ws) const;

    /// Backpropagation through time after forward() on `ws`: `d_output` (hidden x steps *
    /// batch) is the loss's gradient for every returned state. Adds the parameters' gradient
    /// into gradients() (or replaces it with `overwrite`) and leaves the inputs' gradient in
    /// ws.d_input. No gradient flows across a restart, nor into the initial state.
    void backward(const Eigen::Ref<const Matrix>& d_output, std::span<const std::uint8_t> starts,
                  const Eigen::Ref<const Matrix>& input, Workspace& ws, bool overwrite);

  private:
    Eigen::Index gates() const { return 3 * static_cast<Eigen::Index>(hidden_); }
    Eigen::Index hw() const { return gates() * inputs_; }
    Eigen::Index ib() const { return hw() + gates() * hidden_; }
    Eigen::Index hb() const { return ib() + gates(); }

    int inputs_, hidden_;
    Vector parameters_, gradients_;
};

template <class T>
auto BasicGru<T>::forward(const Eigen::Ref<const Matrix>& input,
                          std::span<const std::uint8_t> starts,
                          const Eigen::Ref<const Matrix>& initial,
                          Workspace& ws) const -> const Matrix& {
    const Eigen::Index batch = initial.cols();
    if (input.rows() != inputs_ || initial.rows() != hidden_ || batch < 1 ||
        input.cols() % batch != 0 || starts.size() != static_cast<std::size_t>(input.cols()))
        throw std::invalid_argument(
            "Gru::forward: input " + std::to_string(input.rows()) + " x " +
            std::to_string(input.cols()) + ", initial state " + std::to_string(initial.rows()) +
            " x " + std::to_string(batch) + " and " + std::to_string(starts.size()) +
            " start flags do not fit a GRU of " + std::to_string(inputs_) + " inputs and " +
            std::to_string(hidden_) + " units");
    const Eigen::Index steps = input.cols() / batch, all = input.cols();
    ws.batch = static_cast<int>(batch);
    ws.outputs.resize(hidden_, all);
    ws.previous.resize(hidden_, all);
    ws.gates.resize(gates(), all);
    ws.hidden_n.resize(hidden_, all);
    Matrix hidden_part(gates(), batch);
    for (Eigen::Index t = 0; t < steps; ++t) {
        const Eigen::Index at = t * batch;
        auto h = ws.previous.middleCols(at, batch);
        if (t == 0)
            h = initial;
        else
            h = ws.outputs.middleCols(at - batch, batch);
        for (Eigen::Index b = 0; b < batch; ++b)
            if (starts[static_cast<std::size_t>(at + b)]) h.col(b).setZero();
        auto g = ws.gates.middleCols(at, batch);
        g.noalias() = input_weights() * input.middleCols(at, batch);
        g.colwise() += input_bias();
        hidden_part.noalias() = hidden_weights() * h;
        hidden_part.colwise() += hidden_bias();
        auto rz = g.topRows(2 * hidden_);
        rz = (rz + hidden_part.topRows(2 * hidden_)).unaryExpr(
            [](T v) { return T(1) / (T(1) + std::exp(-v)); });
        ws.hidden_n.middleCols(at, batch) = hidden_part.bottomRows(hidden_);
        auto n = g.bottomRows(hidden_);
        n = (n.array() + g.topRows(hidden_).array() * hidden_part.bottomRows(hidden_).array())
                .tanh()
                .matrix();
        const auto z = g.middleRows(hidden_, hidden_).array();
        ws.outputs.middleCols(at, batch) =
            ((T(1) - z) * n.array() + z * h.array()).matrix();
    }
    return ws.outputs;
}

template <class T>
void BasicGru<T>::backward(const Eigen::Ref<const Matrix>& d_output,
                           std::span<const std::uint8_t> starts,
                           const Eigen::Ref<const Matrix>& input, Workspace& ws, bool overwrite) {
    const Eigen::Index batch = ws.batch, all = ws.outputs.cols();
    if (batch < 1 || all % batch != 0)
        throw std::invalid_argument("Gru::backward: the workspace holds no forward pass");
    if (d_output.rows() != hidden_ || d_output.cols() != all || input.rows() != inputs_ ||
        input.cols() != all || starts.size() != static_cast<std::size_t>(all))
        throw std::invalid_argument(
            "Gru::backward: d_output " + std::to_string(d_output.rows()) + "x" +
            std::to_string(d_output.cols()) + ", input " + std::to_string(input.rows()) + "x" +
            std::to_string(input.cols()) + " and " + std::to_string(starts.size()) +
            " starts; the forward pass was " + std::to_string(hidden_) + "x" +
            std::to_string(all) + ", " + std::to_string(inputs_) + "x" + std::to_string(all) +
            " and " + std::to_string(all));
    if (overwrite) gradients_.setZero();
    Eigen::Map<Matrix> d_wi(gradients_.data(), gates(), inputs_);
    Eigen::Map<Matrix> d_wh(gradients_.data() + hw(), gates(), hidden_);
    Eigen::Map<Vector> d_bi(gradients_.data() + ib(), gates());
    Eigen::Map<Vector> d_bh(gradients_.data() + hb(), gates());
    ws.d_input.resize(inputs_, all);
    Matrix carry = Matrix::Zero(hidden_, batch), dh(hidden_, batch), d_gi(gates(), batch),
        d_gh(gates(), batch);
    const Eigen::Index steps = all / batch;
    for (Eigen::Index t = steps - 1; t >= 0; --t) {
        const Eigen::Index at = t * batch;
        dh = d_output.middleCols(at, batch) + carry;
        const auto g = ws.gates.middleCols(at, batch);
        const auto r = g.topRows(hidden_).array();
        const auto z = g.middleRows(hidden_, hidden_).array();
        const auto n = g.bottomRows(hidden_).array();
        const auto h = ws.previous.middleCols(at, batch).array();
        const auto hn = ws.hidden_n.middleCols(at, batch).array();
        const auto dn_pre = (dh.array() * (T(1) - z) * (T(1) - n * n)).eval();
        const auto dz_pre = (dh.array() * (h - n) * z * (T(1) - z)).eval();
        const auto dr_pre = (dn_pre * hn * r * (T(1) - r)).eval();
        d_gi.topRows(hidden_) = dr_pre.matrix();
        d_gi.middleRows(hidden_, hidden_) = dz_pre.matrix();
        d_gi.bottomRows(hidden_) = dn_pre.matrix();
        d_gh.topRows(2 * hidden_) = d_gi.topRows(2 * hidden_);
        d_gh.bottomRows(hidden_) = (dn_pre * r).matrix();
        d_wi.noalias() += d_gi * input.middleCols(at, batch).transpose();
        d_bi += d_gi.rowwise().sum();
        d_wh.noalias() += d_gh * ws.previous.middleCols(at, batch).transpose();
        d_bh += d_gh.rowwise().sum();
        ws.d_input.middleCols(at, batch).noalias() = input_weights().transpose() * d_gi;
        carry = (dh.array() * z).matrix();
        carry.noalias() += hidden_weights().transpose() * d_gh;
        for (Eigen::Index b = 0; b < batch; ++b)
            if (starts[static_cast<std::size_t>(at + b)]) carry.col(b).setZero();
    }
}

template <class T>
void BasicGru<T>::init_orthogonal(Rng& rng) {
    for (Eigen::Index k = 0; k < 3; ++k) {
        input_weights().middleRows(k * hidden_, hidden_) =
            random_orthogonal<T>(hidden_, inputs_, rng);
        hidden_weights().middleRows(k * hidden_, hidden_) =
            random_orthogonal<T>(hidden_, hidden_, rng);
    }
    input_bias().setZero();
    hidden_bias().setZero();
}

using Gru = BasicGru<float>;
using GruWorkspace = BasicGruWorkspace<float>;

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that uses them.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template class BasicGru<float>;
#endif

}  // namespace maskrl
