#pragma once
/// \file
/// A multilayer perceptron with runtime layer sizes, batched forward and backward passes on
/// Eigen matrices, and orthogonal initialisation; optionally behind a convolutional trunk.
///
/// Layout: a batch is a matrix with one *column* per sample (features x batch), so every layer
/// is one matrix product `W * A` with no transposes. All parameters live in one flat vector
/// (weights then bias, layer by layer), so an optimiser or a checkpoint treats them as one block.
///
/// A network for grid observations has a conv trunk (conv.hpp) before its dense layers: its
/// parameters come first in the same flat vector, forward() runs the trunk and then the
/// layers on the trunk's flat output, and backward() carries the gradient on through the
/// trunk. So whatever handles a network's parameters as one block (Adam, the gradient clip,
/// checkpoints, the trainers' thread teams and shards) handles a conv network unchanged, and a
/// network without a trunk computes exactly what it did before trunks existed. sizes() are the
/// dense layers' (sizes().front() the trunk's output size); input_size() is what the whole
/// network reads.
///
/// `BasicMlp<T>` computes in `T`; PPO trains `Mlp` (float), and the tests check gradients in
/// double. Being a class template, its products and QR are compiled only in the translation
/// units that call them, not in every one that includes this header.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <type_traits>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/conv.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/network_config.hpp"
#include "maskrl/detail/memory.hpp"
#include "maskrl/detail/orthogonal.hpp"
#include "maskrl/precision.hpp"
#include "maskrl/random.hpp"
#include "maskrl/thread_team.hpp"

#ifdef MASKRL_WITH_DNNL
#include "maskrl/detail/dnnl_backend.hpp"
#endif

namespace maskrl {

/// Buffers of one forward/backward pass; reused between calls so that maskrl allocates only
/// when the batch size changes (Eigen's own kernels may still allocate inside a large product;
/// docs/CONCEPTS.md, "Allocations"). `team`, when set, splits the larger products over its
/// threads (results are the same bits with or without it).
template <class T>
struct BasicMlpWorkspace {
    std::vector<MatrixOf<T>> activations;  ///< [0] = input, [l] = layer l output
    std::vector<MatrixOf<T>> deltas;       ///< d_loss_d_preactivation of each layer, same shapes
    ThreadTeam* team = nullptr;       ///< threads for the products (none: the caller's only)
    /// Squared norms of the gradient's blocks, left by backward() in GradientMode::overwrite
    /// (see BasicMlp::gradient_squared_norm); empty when the last backward accumulated.
    std::vector<double> gradient_norm_parts;
    /// bf16 operands of the products (Precision::bf16 only).
    std::vector<std::uint16_t> bf16_a, bf16_b;
    MatrixOf<T> accumulate_scratch;  ///< a bf16 weight gradient before it is added
    BasicConvWorkspace<T> conv;      ///< the conv trunk's buffers (a network with one)
    MatrixOf<T> d_features;          ///< d_loss_d_(trunk output), trunk outputs x batch
};

/// Why Precision::bf16 cannot be used in this build on this CPU, or "" when it can.
inline std::string bf16_unavailable_reason() {
#ifdef MASKRL_HAS_DNNL_BACKEND
    if (dnnl_backend::bf16_support() == dnnl_backend::Bf16Support::none)
        return "precision bf16: this CPU has neither AVX-512 BF16 nor AMX (oneDNN's effective "
               "ISA), so bf16 products would be emulated and slower; use fp32";
    return "";
#else
    return "precision bf16: maskrl was built without its oneDNN backend (link the CMake target "
           "maskrl::dnnl, from libdnnl-dev, or define MASKRL_WITH_DNNL); use fp32";
#endif
}

/// Whether a layer of `outputs` x `inputs` weights over `batch` columns runs its products in
/// bf16 when a network asks for it. A one-column product is bound by reading the weights
/// (Eigen's float32 is faster there, measured on AVX-512 BF16: 44 against 29 GFLOP/s for
/// 1024 x 512), and a narrow layer by converting its operands and calling oneDNN: measured on
/// AVX-512 BF16 without AMX (forward and backward of two layers, bf16 time over float32),
/// 128 outputs cost 1.1 to 1.7 times float32 at 256 to 2 048 columns (the quick preset's
/// [128, 128] networks trained 1.2 times slower with them in bf16), while 256 outputs took
/// 0.5 to 0.9 times at 64 to 1 024 columns and 512 to 2 048 outputs 0.4 to 0.7 times.
inline bool bf16_pays(std::int64_t outputs, std::int64_t inputs, std::int64_t batch) {
    return batch >= 16 && outputs >= 256 &&
           static_cast<double>(outputs) * static_cast<double>(inputs) * static_cast<double>(batch) >=
               double{1 << 21};
}

/// Whether backward() adds into the gradient vector or replaces its contents.
enum class GradientMode : int {
    accumulate = 0,  ///< gradients() += this batch's gradient
    overwrite = 1,   ///< gradients() = this batch's gradient (no zero_gradients() needed)
};

/// A fully connected network computing in `T`: `sizes = {inputs, hidden..., outputs}`.
template <class T>
class BasicMlp {
public:
    using Scalar = T;                          ///< the arithmetic type
    using Matrix = MatrixOf<T>;                ///< features x batch
    using Vector = VectorOf<T>;                ///< flat parameters, gradients
    using Workspace = BasicMlpWorkspace<T>;    ///< buffers of forward() and backward()

    /// The most inputs a network takes (an observation's largest size, 2^24 values).
    static constexpr int max_input_size = 1 << 24;
    /// The most units of any other layer (an action space's largest head, 2^22 logits); a
    /// checkpoint holds any network within both limits.
    static constexpr int max_layer_size = 1 << 22;

    BasicMlp() = default;

    /// Builds a network with the given layer sizes (at least input and output) and zeros;
    /// with a `trunk`, the dense layers read its output (sizes.front() must be its
    /// output_size()). Sizes outside 1 to max_input_size (the input) or max_layer_size (the
    /// others) throw std::invalid_argument, as do more parameters (with their gradients) than
    /// this process may hold (usable_memory_bytes).
    BasicMlp(std::vector<int> sizes, Activation hidden_activation,
             BasicConvStack<T> trunk = {})
        : sizes_(std::move(sizes)), activation_(hidden_activation), trunk_(std::move(trunk)) {
        if (sizes_.size() < 2)
            throw std::invalid_argument("Mlp needs at least an input and an output size");
        if (activation_ != Activation::relu && activation_ != Activation::tanh)
            throw std::invalid_argument(
                "Mlp: activation " + std::to_string(static_cast<int>(activation_)) +
                ", expected Activation::relu (0) or Activation::tanh (1)");
        for (std::size_t l = 0; l < sizes_.size(); ++l) {
            const int most = l == 0 ? max_input_size : max_layer_size;
            if (sizes_[l] <= 0 || sizes_[l] > most)
                throw std::invalid_argument(
                    "Mlp layer " + std::to_string(l) + (l == 0 ? " (the input)" : "") +
                    " has " + std::to_string(sizes_[l]) + " units, expected 1 to " +
                    std::to_string(most));
        }
        if (!trunk_.empty() && sizes_.front() != trunk_.output_size())
            throw std::invalid_argument("Mlp: the first dense layer takes " +
                                        std::to_string(sizes_.front()) + " inputs, its conv "
                                        "trunk (" + trunk_.describe() + ") gives " +
                                        std::to_string(trunk_.output_size()));
        offsets_.push_back(trunk_.parameter_count());
        for (int l = 0; l + 1 < static_cast<int>(sizes_.size()); ++l)
            offsets_.push_back(offsets_.back() +
                               static_cast<Eigen::Index>(sizes_[l + 1]) * (sizes_[l] + 1));
        detail::check_network_memory("Mlp (" + describe_shape() + ")",
                                     static_cast<double>(offsets_.back()),
                                     sizeof(T));
        parameters_.setZero(offsets_.back());
        gradients_.setZero(offsets_.back());
    }

    /// Orthogonal initialisation (as in PPO implementations): each weight matrix is a random
    /// orthogonal matrix scaled by `hidden_gain` (hidden layers) or `output_gain` (last
    /// layer); biases are zero.
    /// A conv trunk's kernels are drawn first, with `hidden_gain`.
    void init_orthogonal(Rng& rng, T hidden_gain, T output_gain);

    /// Number of weight layers.
    int layer_count() const { return static_cast<int>(sizes_.size()) - 1; }
    /// Dense layer sizes, input first (after a conv trunk: its output size first).
    const std::vector<int>& sizes() const { return sizes_; }
    /// Values the network reads per sample (the trunk's grid, when it has one).
    int input_size() const {
        return !trunk_.empty() ? trunk_.input_size() : sizes_.empty() ? 0 : sizes_.front();
    }
    /// The conv trunk before the dense layers (empty() when there is none).
    const BasicConvStack<T>& trunk() const { return trunk_; }
    /// Output size (0 for a default-constructed network, as input_size()).
    int output_size() const { return sizes_.empty() ? 0 : sizes_.back(); }
    /// Hidden nonlinearity.
    Activation activation() const { return activation_; }

    /// All parameters, flat (the trunk's, then layer by layer: weights column-major, bias).
    Vector& parameters() { return parameters_; }
    const Vector& parameters() const { return parameters_; }
    /// Gradient accumulator, same layout as parameters().
    Vector& gradients() { return gradients_; }
    const Vector& gradients() const { return gradients_; }

    /// Weight of layer l: outputs x inputs.
    Eigen::Map<Matrix> weight(int l) { return {parameters_.data() + offsets_[l], rows(l), cols(l)}; }
    Eigen::Map<const Matrix> weight(int l) const {
        return {parameters_.data() + offsets_[l], rows(l), cols(l)};
    }
    /// Bias of layer l: outputs.
    Eigen::Map<Vector> bias(int l) { return {parameters_.data() + bias_offset(l), rows(l)}; }
    Eigen::Map<const Vector> bias(int l) const {
        return {parameters_.data() + bias_offset(l), rows(l)};
    }

    /// The precision of the products. Precision::bf16 needs the oneDNN backend
    /// (MASKRL_WITH_DNNL, CMake target maskrl::dnnl) and a CPU with bf16 instructions; without
    /// them it throws std::invalid_argument saying which is missing. In bf16 the network keeps
    /// a bf16 copy of its parameters, which init_orthogonal(), refresh_bf16() and the
    /// optimiser step (through bf16_parameters()) keep up to date.
    void set_precision(Precision p) {
        if (p == Precision::bf16) {
            require_bf16();
            precision_ = p;
            refresh_bf16();
        } else {
            precision_ = p;
            parameters_bf16_.clear();
            parameters_bf16_.shrink_to_fit();
        }
    }
    Precision precision() const { return precision_; }

    /// Rewrites the bf16 copy from parameters() (after changing them other than through the
    /// optimiser); does nothing in float32.
    void refresh_bf16() {
        if (precision_ != Precision::bf16) return;
        parameters_bf16_.resize(static_cast<std::size_t>(parameters_.size()));
        if constexpr (std::is_same_v<T, float>)
            to_bf16(parameters_.data(), parameters_bf16_.data(), parameters_bf16_.size());
        else
            for (Eigen::Index i = 0; i < parameters_.size(); ++i)
                parameters_bf16_[static_cast<std::size_t>(i)] =
                    to_bf16(static_cast<float>(parameters_(i)));
    }
    /// The bf16 copy of the parameters (same layout), empty in float32: for an optimiser that
    /// writes it in the same pass as the parameters.
    std::span<std::uint16_t> bf16_parameters() { return parameters_bf16_; }

    /// Whether layer l's products run in bf16 for `batch` samples.
    bool layer_uses_bf16(int l, Eigen::Index batch) const {
        return precision_ == Precision::bf16 && bf16_pays(rows(l), cols(l), batch);
    }

    /// Multiply-add count of one forward pass for `batch` samples (a FLOP is 2 of them).
    double forward_flops(int batch) const {
        double flops = trunk_.forward_flops(batch);
        for (int l = 0; l < layer_count(); ++l) flops += 2.0 * rows(l) * cols(l) * batch;
        return flops;
    }

    /// Forward pass. `input`: inputs x batch. Returns outputs x batch, valid until the next call
    /// with the same workspace.
    ///
    /// Each layer's product, bias and nonlinearity run in row blocks whose boundaries depend on
    /// the layer's shape only; a workspace team computes the blocks in parallel.
    const Matrix& forward(const Eigen::Ref<const Matrix>& input, Workspace& ws) const;

    /// Backward pass after forward() on the same workspace. `d_loss_d_output`: outputs x batch.
    /// Adds d_loss_d_parameters into gradients() (call zero_gradients() first), or with
    /// GradientMode::overwrite replaces them.
    ///
    /// Per layer, the weight gradient (columns) and the input gradient (rows) are split over
    /// the same blocks of the layer's inputs, computed in parallel with a workspace team.
    void backward(const Eigen::Ref<const Matrix>& d_loss_d_output, Workspace& ws,
                  GradientMode mode = GradientMode::accumulate);

    /// Squared norm of gradients() as the last backward() in GradientMode::overwrite on `ws`
    /// wrote it, summed from the blocks' norms that pass took while each block was in cache
    /// (T within a block, double across blocks, in a fixed order). Throws
    /// std::logic_error when the last backward on `ws` accumulated instead.
    double gradient_squared_norm(const Workspace& ws) const {
        if (ws.gradient_norm_parts.size() != norm_part_count())
            throw std::logic_error("Mlp::gradient_squared_norm: the last backward() on this "
                                   "workspace did not use GradientMode::overwrite");
        double sum = 0;
        for (double part : ws.gradient_norm_parts) sum += part;
        return sum;
    }

    /// After backward() on `ws`: the loss's gradient for the inputs of the last forward()
    /// (inputs x batch) into `d_input` (backward() itself skips it, as PPO's networks read the
    /// observation). For a network behind another layer, such as a GRU.
    void input_gradient(const Workspace& ws, Matrix& d_input) const;

    /// Sets the gradient accumulator to zero.
    void zero_gradients() { gradients_.setZero(); }

    /// Whether two networks have the same shape and activation (and conv trunk).
    bool same_shape(const BasicMlp& other) const {
        return sizes_ == other.sizes_ && activation_ == other.activation_ &&
               trunk_ == other.trunk_;
    }

    /// The shape in words: "conv trunk <trunk> -> dense 1152 x 64 x 9 (relu)", for messages.
    std::string describe_shape() const {
        std::string dense;
        for (std::size_t i = 0; i < sizes_.size(); ++i)
            dense += (i ? " x " : "") + std::to_string(sizes_[i]);
        dense += activation_ == Activation::relu ? " (relu)" : " (tanh)";
        return trunk_.empty() ? "dense " + dense
                              : "conv trunk " + trunk_.describe() + ", then dense " + dense;
    }

private:
    // Slots of gradient_norm_parts: max_blocks + 1 per dense layer, then one for the trunk.
    std::size_t norm_part_count() const {
        return static_cast<std::size_t>(layer_count() * (max_blocks + 1)) +
               (trunk_.empty() ? 0 : 1);
    }

    // After the dense layers' backward pass on a network with a trunk: the first dense
    // layer's weight gradient (`store` as for the others) and d_loss_d_features = W_0^T
    // delta_0 (the trunk's output is the layer's input, with no nonlinearity between: the
    // trunk applies its own), then the trunk's backward pass, whose squared norm takes the
    // last slot.
    template <class Store>
    void backward_into_trunk(Workspace& ws, bool overwrite, const Store& store) {
        const Matrix& delta = ws.deltas[0];
        const Matrix& features = ws.activations[0];
        const Eigen::Index batch = delta.cols();
        if (!layer_uses_bf16(0, batch)) {
            const Blocks blocks(cols(0), 2 * work(0, batch), batch);
            run_chunks(ws.team, blocks.count, [&](int c) {
                const Eigen::Index k0 = blocks.begin(c), n = blocks.size(c);
                store(gradient_weight(0).middleCols(k0, n),
                      delta * features.middleRows(k0, n).transpose(), part(0, c));
            });
        }
        if (ws.d_features.rows() != cols(0) || ws.d_features.cols() != batch)
            ws.d_features.resize(cols(0), batch);
        ws.d_features.noalias() = weight(0).transpose() * delta;
        ws.conv.team = ws.team;
        trunk_.backward(parameters_.data(), gradients_.data(), features, ws.d_features, ws.conv,
                        overwrite);
        if (overwrite)
            ws.gradient_norm_parts.back() =
                gradients_.head(trunk_.parameter_count()).squaredNorm();
    }

    void require_bf16() const {
        if constexpr (!std::is_same_v<T, float>)
            throw std::invalid_argument("Mlp: bf16 products are for float networks only");
        if (const std::string why = bf16_unavailable_reason(); !why.empty())
            throw std::invalid_argument(why);
    }

    // dst = src * wei (row-major, as dnnl_backend::GemmShape) split into blocks of dst's rows,
    // each one single-threaded oneDNN call, which the workspace team runs. The blocks depend on
    // the shape alone, so the bits do not depend on the team's size; and oneDNN starts no
    // OpenMP threads of its own, which would spin on the cores the team needs next.
    static void split_gemm_bf16([[maybe_unused]] std::int64_t m, [[maybe_unused]] std::int64_t n,
                                [[maybe_unused]] std::int64_t k,
                                [[maybe_unused]] bool transposed_wei,
                                [[maybe_unused]] const std::uint16_t* src,
                                [[maybe_unused]] const std::uint16_t* wei,
                                [[maybe_unused]] float* dst, [[maybe_unused]] Workspace& ws,
                                [[maybe_unused]] double* block_norms = nullptr) {
#ifdef MASKRL_HAS_DNNL_BACKEND
        const std::int64_t count = std::clamp<std::int64_t>(m / 32, 1, max_blocks);
        std::int64_t step = (m + count - 1) / count;
        step = (step + 15) / 16 * 16;
        const int blocks = static_cast<int>((m + step - 1) / step);
        run_chunks(ws.team, blocks, [&](int c) {
            const std::int64_t m0 = c * step, rows = std::min(step, m - m0);
            dnnl_backend::gemm_bf16({rows, n, k, transposed_wei}, src + m0 * k, wei, dst + m0 * n,
                                    1);
            // the block's squared norm while it is still in cache (a gradient's clip needs it)
            if (block_norms != nullptr)
                block_norms[c] = Eigen::Map<const Eigen::VectorXf>(dst + m0 * n, rows * n)
                                     .squaredNorm();
        });
#endif
    }

    // out (rows x batch) = W_l in, with bf16 operands and float32 accumulation.
    void product_bf16([[maybe_unused]] int l, [[maybe_unused]] const Matrix& in,
                      [[maybe_unused]] Matrix& out, [[maybe_unused]] Workspace& ws) const {
#ifdef MASKRL_HAS_DNNL_BACKEND
        if constexpr (std::is_same_v<T, float>) {
            const Eigen::Index batch = in.cols(), k = cols(l), r = rows(l);
            to_bf16_copy(in.data(), static_cast<std::size_t>(k * batch), ws.bf16_a);
            // row-major: out^T (batch x r) = in^T (batch x k) * W^T (k x r), W^T row-major
            // being W column-major
            split_gemm_bf16(batch, r, k, false, ws.bf16_a.data(),
                            parameters_bf16_.data() + offsets_[l], out.data(), ws);
        }
#endif
    }

    // Layer l's weight gradient (written, or added with !overwrite, plus its norm) and, when
    // `prev` is given, the input gradient through the previous layer's nonlinearity.
    void backward_bf16([[maybe_unused]] int l, [[maybe_unused]] const Matrix& delta,
                       [[maybe_unused]] const Matrix& in, [[maybe_unused]] Matrix* prev,
                       [[maybe_unused]] bool overwrite, [[maybe_unused]] Workspace& ws) {
#ifdef MASKRL_HAS_DNNL_BACKEND
        if constexpr (std::is_same_v<T, float>) {
            const Eigen::Index batch = in.cols(), k = cols(l), r = rows(l);
            to_bf16_copy(delta.data(), static_cast<std::size_t>(r * batch), ws.bf16_b);
            // dW column-major (r x k) is row-major dW^T (k x r) = in (k x batch) * delta^T:
            // `in` goes in transposed (row-major k x batch), delta^T row-major is delta
            ws.bf16_a.resize(static_cast<std::size_t>(k * batch));
            for (Eigen::Index b = 0; b < batch; ++b)
                for (Eigen::Index i = 0; i < k; ++i)
                    ws.bf16_a[static_cast<std::size_t>(i * batch + b)] = to_bf16(in(i, b));
            auto g = gradient_weight(l);
            if (overwrite) {
                split_gemm_bf16(k, r, batch, false, ws.bf16_a.data(), ws.bf16_b.data(), g.data(),
                                ws, &ws.gradient_norm_parts[part(l, 0)]);
            } else {
                ws.accumulate_scratch.resize(r, k);
                split_gemm_bf16(k, r, batch, false, ws.bf16_a.data(), ws.bf16_b.data(),
                                ws.accumulate_scratch.data(), ws);
                g += ws.accumulate_scratch;
            }
            if (prev == nullptr) return;
            // row-major: prev^T (batch x k) = delta^T (batch x r) * W (r x k), W row-major being
            // W^T column-major: the weights go in transposed
            split_gemm_bf16(batch, k, r, true, ws.bf16_b.data(),
                            parameters_bf16_.data() + offsets_[l], prev->data(), ws);
            apply_activation_derivative(in, *prev);
        }
#endif
    }

    static void to_bf16_copy(const float* x, std::size_t n, std::vector<std::uint16_t>& out) {
        out.resize(n);
        to_bf16(x, out.data(), n);
    }

    // Row (or column) blocks of a layer: a multiple of 16 entries each (one AVX-512 register
    // of floats), as many as chunk_count() allows for the layer's work. A product with a few
    // columns is bound by reading the weights, not by arithmetic, so it is split from far less
    // work: then each core reads (and keeps in its cache) only its share of the weights.
    struct Blocks {
        Blocks(Eigen::Index extent, double work, Eigen::Index batch) : extent(extent) {
            const Eigen::Index most = std::max<Eigen::Index>(1, extent / 64);
            const double min_work = batch <= 8 ? double{1 << 16} : double{1 << 20};
            count = static_cast<int>(std::min<Eigen::Index>(chunk_count(work, min_work), most));
            step = (extent + count - 1) / count;
            step = (step + 15) / 16 * 16;
            count = static_cast<int>((extent + step - 1) / step);
        }
        Eigen::Index begin(int c) const { return c * step; }
        Eigen::Index size(int c) const { return std::min(step, extent - begin(c)); }
        Eigen::Index extent = 0, step = 0;
        int count = 1;
    };

    void check_output_gradient(const Eigen::Ref<const Matrix>& d, const Workspace& ws) const {
        if (ws.activations.size() != sizes_.size() || d.rows() != output_size() ||
            d.cols() != ws.activations.back().cols())
            throw std::invalid_argument(
                "Mlp::backward: output gradient is " + std::to_string(d.rows()) + " x " +
                std::to_string(d.cols()) + ", expected " + std::to_string(output_size()) +
                " x the batch of the last forward() on this workspace");
    }

    static constexpr int max_blocks = 8;  // chunk_count()'s default maximum
    static std::size_t part(int layer, int block) {
        return static_cast<std::size_t>(layer * (max_blocks + 1) + block);
    }

    double work(int l, Eigen::Index batch) const {
        return static_cast<double>(rows(l)) * static_cast<double>(cols(l)) *
               static_cast<double>(batch);
    }

    Eigen::Index rows(int l) const { return sizes_[l + 1]; }
    Eigen::Index cols(int l) const { return sizes_[l]; }
    Eigen::Index bias_offset(int l) const { return offsets_[l] + rows(l) * cols(l); }
    Eigen::Map<Matrix> gradient_weight(int l) {
        return {gradients_.data() + offsets_[l], rows(l), cols(l)};
    }
    Eigen::Map<Vector> gradient_bias(int l) {
        return {gradients_.data() + bias_offset(l), rows(l)};
    }

    void prepare(Workspace& ws, Eigen::Index batch) const {
        const std::size_t n = sizes_.size();
        if (ws.activations.size() != n) ws.activations.resize(n);
        if (ws.deltas.size() != n - 1) ws.deltas.resize(n - 1);
        for (std::size_t l = 0; l < n; ++l)
            if (ws.activations[l].rows() != sizes_[l] || ws.activations[l].cols() != batch)
                ws.activations[l].resize(sizes_[l], batch);
        for (std::size_t l = 0; l + 1 < n; ++l)
            if (ws.deltas[l].rows() != sizes_[l + 1] || ws.deltas[l].cols() != batch)
                ws.deltas[l].resize(sizes_[l + 1], batch);
    }

    template <class Z>
    void apply_activation(Z&& z) const {
        if (activation_ == Activation::relu)
            z = z.cwiseMax(T(0));
        else
            z = z.array().tanh().matrix();
    }

    // `a` is the activation output f(z); `d` holds dL/da on entry and dL/dz on exit.
    template <class A, class D>
    void apply_activation_derivative(const A& a, D&& d) const {
        if (activation_ == Activation::relu)
            d = (a.array() > T(0)).select(d, T(0));
        else
            d.array() *= T(1) - a.array().square();  // tanh' = 1 - tanh^2
    }

    std::vector<int> sizes_;
    Activation activation_ = Activation::relu;
    BasicConvStack<T> trunk_;  // empty(): none
    std::vector<Eigen::Index> offsets_;  // start of each layer's weights in parameters_
    Vector parameters_;
    Vector gradients_;
    Precision precision_ = Precision::fp32;
    std::vector<std::uint16_t> parameters_bf16_;  // Precision::bf16: the products' weights
};

template <class T>
auto BasicMlp<T>::forward(const Eigen::Ref<const Matrix>& input,
                          Workspace& ws) const -> const Matrix& {
    if (input.rows() != input_size())
        throw std::invalid_argument("Mlp::forward: input has " + std::to_string(input.rows()) +
                                    " rows, network expects " + std::to_string(input_size()));
    prepare(ws, input.cols());
    if (trunk_.empty()) {
        ws.activations[0] = input;
    } else {
        ws.conv.team = ws.team;
        trunk_.forward(parameters_.data(), input, ws.activations[0], ws.conv);
    }
    const Eigen::Index batch = input.cols();
    for (int l = 0; l < layer_count(); ++l) {
        const Matrix& in = ws.activations[l];
        Matrix& out = ws.activations[l + 1];
        const bool hidden = l + 1 < layer_count();
        const Blocks blocks(rows(l), work(l, batch), batch);
        const bool bf16 = layer_uses_bf16(l, batch);
        if (bf16) product_bf16(l, in, out, ws);
        const auto block = [&](int c) {
            const Eigen::Index r0 = blocks.begin(c), n = blocks.size(c);
            auto z = out.middleRows(r0, n);
            if (!bf16) z.noalias() = weight(l).middleRows(r0, n) * in;
            z.colwise() += bias(l).segment(r0, n);
            if (hidden) apply_activation(z);
        };
        run_chunks(ws.team, blocks.count, block);
    }
    return ws.activations.back();
}

template <class T>
void BasicMlp<T>::backward(const Eigen::Ref<const Matrix>& d_loss_d_output, Workspace& ws,
                           GradientMode mode) {
    check_output_gradient(d_loss_d_output, ws);
    const int last = layer_count() - 1;
    const bool overwrite = mode == GradientMode::overwrite;
    if (overwrite)
        ws.gradient_norm_parts.assign(norm_part_count(), 0.0);
    else
        ws.gradient_norm_parts.clear();
    ws.deltas[last] = d_loss_d_output;
    const Eigen::Index batch = d_loss_d_output.cols();
    // writes (or adds) one block of a weight gradient; on overwrite also its norm, taken
    // while the block is still in cache, which saves a pass over memory
    const auto store = [&](auto g, const auto& product, std::size_t slot) {
        if (overwrite) {
            g.noalias() = product;
            ws.gradient_norm_parts[slot] = g.squaredNorm();
        } else {
            g.noalias() += product;
        }
    };
    for (int l = last; l >= 0; --l) {
        const Matrix& delta = ws.deltas[l];
        const Matrix& in = ws.activations[l];
        // z = W a + b  =>  dL/dW = delta a^T, dL/db = sum over the batch of delta
        if (overwrite) {
            gradient_bias(l) = delta.rowwise().sum();
            ws.gradient_norm_parts[part(l, max_blocks)] = gradient_bias(l).squaredNorm();
        } else {
            gradient_bias(l) += delta.rowwise().sum();
        }
        if (layer_uses_bf16(l, batch)) {
            backward_bf16(l, delta, in, l > 0 ? &ws.deltas[l - 1] : nullptr, overwrite, ws);
            if (l == 0) break;
            continue;
        }
        if (l == 0 && !trunk_.empty()) break;  // its weight gradient below, with the trunk's
        if (l == 0) {
            // no input gradient: split the weight gradient by rows instead (the first
            // layer has few inputs and many outputs)
            const Blocks blocks(rows(l), work(l, batch), batch);
            const auto block = [&](int c) {
                const Eigen::Index r0 = blocks.begin(c), n = blocks.size(c);
                store(gradient_weight(l).middleRows(r0, n),
                      delta.middleRows(r0, n) * in.transpose(), part(l, c));
            };
            run_chunks(ws.team, blocks.count, block);
            break;
        }
        Matrix& prev = ws.deltas[l - 1];
        const Blocks blocks(cols(l), 2 * work(l, batch), batch);
        const auto block = [&](int c) {
            const Eigen::Index k0 = blocks.begin(c), n = blocks.size(c);
            store(gradient_weight(l).middleCols(k0, n),
                  delta * in.middleRows(k0, n).transpose(), part(l, c));
            // dL/da_prev = W^T delta; then through the nonlinearity a_prev = f(z_prev)
            auto d = prev.middleRows(k0, n);
            d.noalias() = weight(l).middleCols(k0, n).transpose() * delta;
            apply_activation_derivative(in.middleRows(k0, n), d);
        };
        run_chunks(ws.team, blocks.count, block);
    }
    if (!trunk_.empty()) backward_into_trunk(ws, overwrite, store);
}

template <class T>
void BasicMlp<T>::input_gradient(const Workspace& ws, Matrix& d_input) const {
    if (!trunk_.empty())
        throw std::logic_error("Mlp::input_gradient: not for a network with a conv trunk "
                               "(its backward() ends at the trunk's input)");
    if (ws.deltas.empty() || ws.deltas[0].rows() != rows(0))
        throw std::logic_error("Mlp::input_gradient: no backward() on this workspace");
    d_input.noalias() = weight(0).transpose() * ws.deltas[0];
}

template <class T>
void BasicMlp<T>::init_orthogonal(Rng& rng, T hidden_gain, T output_gain) {
    if (!trunk_.empty()) trunk_.init_orthogonal(parameters_.data(), rng, hidden_gain);
    for (int l = 0; l < layer_count(); ++l) {
        const T gain = l + 1 == layer_count() ? output_gain : hidden_gain;
        weight(l) = random_orthogonal<T>(rows(l), cols(l), rng) * gain;
        bias(l).setZero();
    }
    refresh_bf16();
}

/// The float network PPO trains.
using Mlp = BasicMlp<float>;
/// Buffers of an Mlp's passes.
using MlpWorkspace = BasicMlpWorkspace<float>;

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that uses them.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template class BasicMlp<float>;
#endif

}  // namespace maskrl
