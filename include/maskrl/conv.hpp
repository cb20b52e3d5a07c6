#pragma once
/// \file
/// Convolutional layers on channel-major grids, batched: Conv2d (stride 1, no padding, then a
/// ReLU), MaxPool2d(2), and the trunk a network runs them in (BasicConvStack).
///
/// Layout: as everywhere in maskrl, a batch is a matrix of one column per sample; a grid
/// sample of shape C x H x W is a column of C * H * W values, channel-major (GridShape). A
/// layer's output is again such a grid, so flattening the trunk's output for the dense layers
/// after it is no operation at all: its columns already are the flat features.
///
/// A convolution is one matrix product (im2col): every output cell's receptive field, C * k * k
/// values, is copied into a row of `columns` (cells x C k k), and `columns W^T` (W: out x
/// C k k) gives every output plane at once, each plane of a sample a run of consecutive
/// entries, as the channel-major output stores it. The batch is cut into groups of samples
/// whose columns fit a fixed budget, so the buffer stays bounded while each product still has
/// thousands of rows and runs near the GEMM ceiling (OpenBLAS through Eigen where the program
/// links it). The backward pass rebuilds a group's columns rather than keeping them from the
/// forward pass (a copy is far cheaper than the product, and the memory would be the batch's
/// input times k k).
///
/// Parameters live in a flat block the owner passes in (BasicMlp keeps the trunk's at the
/// start of its one vector): per convolution, its weights (out x C k k, column-major) then its
/// bias (out); a pool has none. Work is split over a workspace's ThreadTeam in blocks that
/// depend on the shapes alone, so the bits do not depend on the thread count.

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "maskrl/detail/orthogonal.hpp"
#include "maskrl/grid_shape.hpp"
#include "maskrl/matrix.hpp"
#include "maskrl/network_config.hpp"
#include "maskrl/random.hpp"
#include "maskrl/thread_team.hpp"

namespace maskrl {

/// The grid `layer` makes of `in`; throws std::invalid_argument naming the layer when `in` is
/// too small for it (a kernel wider than the grid, a pool of a grid under 2 x 2).
inline GridShape conv_output_shape(const GridShape& in, const ConvLayer& layer) {
    if (layer.kind == ConvLayer::Kind::maxpool2) {
        // a pool has no planes or kernel of its own: a value there is a mistake, and a file
        // could not keep it (checkpoints write a pool as ConvLayer::maxpool2())
        if (layer.out_channels != 0 || layer.kernel != 0)
            throw std::invalid_argument("maxpool2 with out_channels = " +
                                        std::to_string(layer.out_channels) + ", kernel = " +
                                        std::to_string(layer.kernel) +
                                        ": expected 0 and 0 (ConvLayer::maxpool2())");
        if (in.height < 2 || in.width < 2)
            throw std::invalid_argument("maxpool2 on a grid of " + in.describe() +
                                        ": a 2 x 2 pool needs at least 2 rows and 2 columns");
        return {in.channels, in.height / 2, in.width / 2};
    }
    if (layer.kind != ConvLayer::Kind::conv)
        throw std::invalid_argument("ConvLayer.kind = " +
                                    std::to_string(static_cast<int>(layer.kind)) +
                                    ", expected conv or maxpool2");
    if (layer.out_channels < 1 || layer.out_channels > ConvLayer::max_out_channels)
        throw std::invalid_argument("ConvLayer.out_channels = " +
                                    std::to_string(layer.out_channels) + ", expected 1 to " +
                                    std::to_string(ConvLayer::max_out_channels));
    if (layer.kernel < 1 || layer.kernel > ConvLayer::max_kernel)
        throw std::invalid_argument("ConvLayer.kernel = " + std::to_string(layer.kernel) +
                                    ", expected 1 to " + std::to_string(ConvLayer::max_kernel));
    if (layer.kernel > in.height || layer.kernel > in.width)
        throw std::invalid_argument(layer.describe() + " on a grid of " + in.describe() +
                                    ": the kernel must be 1 to min(H, W) = " +
                                    std::to_string(std::min(in.height, in.width)));
    return {layer.out_channels, in.height - layer.kernel + 1, in.width - layer.kernel + 1};
}

namespace detail {

/// Blocks of `extent` items (columns of a product, samples) for a ThreadTeam: as many as
/// chunk_count() allows for `work` multiply-adds, each a multiple of `align` items but the
/// last; they depend on the arguments alone. No items (an empty batch): no blocks.
struct ConvBlocks {
    ConvBlocks(Eigen::Index extent, double work, Eigen::Index align = 16) : extent(extent) {
        if (extent <= 0) {
            count = 0;
            return;
        }
        const Eigen::Index most =
            std::max<Eigen::Index>(1, extent / std::max<Eigen::Index>(align, 1));
        count = static_cast<int>(std::min<Eigen::Index>(chunk_count(work), most));
        step = (extent + count - 1) / count;
        step = (step + align - 1) / align * align;
        count = static_cast<int>((extent + step - 1) / step);
    }
    Eigen::Index begin(int c) const { return c * step; }
    Eigen::Index size(int c) const { return std::min(step, extent - begin(c)); }
    Eigen::Index extent = 0, step = 1;
    int count = 1;
};

}  // namespace detail

/// Buffers of a BasicConvStack's forward and backward passes, reused between calls (they grow
/// only when the batch does). `team`, when set, splits the work over its threads (the same
/// bits with or without it).
template <class T>
struct BasicConvWorkspace {
    std::vector<MatrixOf<T>> inputs;  ///< [l] = layer l's input (grid size x batch); [0] the batch
    std::vector<MatrixOf<T>> deltas;  ///< [l] = d_loss_d_input of layer l, where it is needed
    /// [l] = a pool's choice per output value: the index, in its input column, of the maximum
    /// (empty for a convolution).
    std::vector<Eigen::Matrix<std::int32_t, Eigen::Dynamic, Eigen::Dynamic>> pool_argmax;
    // One group's matrices, as storage the layers share (each views it in its own shape, so
    // it grows to the largest layer's once and is never reallocated after):
    VectorOf<T> columns;        ///< im2col of one group: (group samples * cells) x C k k
    VectorOf<T> planes;         ///< columns W^T of one group, or its gradient: cells x out
    VectorOf<T> column_deltas;  ///< d_loss_d_columns of one group, as `columns`
    ThreadTeam* team = nullptr;  ///< threads for the work (none: the caller's only)
};

/// A stack of Conv2d (+ ReLU) and MaxPool2d(2) layers on a grid of `input_shape()`, computing
/// in `T` on parameters it does not own (see the file comment). Default-constructed: no layers
/// (empty()), the state of a network without a trunk.
template <class T>
class BasicConvStack {
public:
    using Matrix = MatrixOf<T>;              ///< grid size x batch
    using Workspace = BasicConvWorkspace<T>;  ///< buffers of forward() and backward()

    /// Values of one group's im2col columns, at most (2^22 floats, 16 MiB); a group is at
    /// least one sample.
    static constexpr Eigen::Index group_budget = Eigen::Index{1} << 22;

    /// Values of any grid of the trunk per sample, at most (its input's and each layer's
    /// output: 2^24, an observation's largest size).
    static constexpr long long max_grid_values = 1LL << 24;

    /// Largest extent (planes, rows or columns) of the input grid.
    static constexpr int max_extent = 4096;
    /// Layers, at most.
    static constexpr int max_layers = ConvLayer::max_layers;

    BasicConvStack() = default;

    /// A trunk of `layers` (input first) on grids of `input`; throws std::invalid_argument
    /// naming the layer that does not fit (conv_output_shape) or writes more than
    /// max_grid_values, or an empty list.
    BasicConvStack(GridShape input, std::vector<ConvLayer> layers)
        : layers_(std::move(layers)) {
        if (!input.valid())
            throw std::invalid_argument("conv trunk: the grid " + input.describe() +
                                        " has an extent below 1");
        if (std::max({input.channels, input.height, input.width}) > max_extent)
            throw std::invalid_argument("conv trunk: the grid " + input.describe() +
                                        " has an extent above " + std::to_string(max_extent));
        if (input.size() > max_grid_values)
            throw std::invalid_argument("conv trunk: the grid " + input.describe() + " has " +
                                        std::to_string(input.size()) + " values, at most " +
                                        std::to_string(max_grid_values));
        if (layers_.empty())
            throw std::invalid_argument("conv trunk: no layers (a network without a trunk "
                                        "has an empty NetworkConfig.conv)");
        if (layers_.size() > static_cast<std::size_t>(max_layers))
            throw std::invalid_argument("conv trunk: " + std::to_string(layers_.size()) +
                                        " layers, at most " + std::to_string(max_layers));
        shapes_.push_back(input);
        offsets_.push_back(0);
        for (std::size_t l = 0; l < layers_.size(); ++l) {
            GridShape out;
            try {
                out = conv_output_shape(shapes_.back(), layers_[l]);
            } catch (const std::invalid_argument& e) {
                throw std::invalid_argument("conv trunk layer " + std::to_string(l) + ": " +
                                            e.what());
            }
            if (out.size() > max_grid_values)
                throw std::invalid_argument("conv trunk layer " + std::to_string(l) + " writes " +
                                            out.describe() + ", " + std::to_string(out.size()) +
                                            " values, at most " + std::to_string(max_grid_values));
            shapes_.push_back(out);
            const Eigen::Index weights =
                is_conv(l) ? Eigen::Index{out.channels} * (patch(l) + 1) : 0;
            offsets_.push_back(offsets_.back() + weights);
        }
    }

    /// Whether the trunk has no layers (a network reads its observation directly).
    bool empty() const { return layers_.empty(); }
    /// Its layers, input first.
    const std::vector<ConvLayer>& layers() const { return layers_; }
    /// Number of layers.
    int layer_count() const { return static_cast<int>(layers_.size()); }
    /// The grid it reads.
    GridShape input_shape() const { return shapes_.empty() ? GridShape{} : shapes_.front(); }
    /// The grid it writes (the dense layers' input, flat).
    GridShape output_shape() const { return shapes_.empty() ? GridShape{} : shapes_.back(); }
    /// The grid layer l writes.
    GridShape output_shape(int l) const { return shapes_[static_cast<std::size_t>(l) + 1]; }
    /// Values it reads per sample.
    int input_size() const { return static_cast<int>(input_shape().size()); }
    /// Values it writes per sample.
    int output_size() const { return static_cast<int>(output_shape().size()); }
    /// Parameters of all its convolutions.
    Eigen::Index parameter_count() const { return offsets_.empty() ? 0 : offsets_.back(); }

    /// Weights of convolution l in `parameters`: out x C k k, entry (o, (c k + dy) k + dx)
    /// the weight of input plane c at offset (dy, dx) for output plane o (PyTorch's
    /// weight[o][c][dy][dx], each output plane's kernels one row).
    Eigen::Map<const Matrix> weight(const T* parameters, int l) const {
        return {parameters + offsets_[l], out_planes(l), patch(l)};
    }
    /// Bias of convolution l in `parameters`: out.
    Eigen::Map<const VectorOf<T>> bias(const T* parameters, int l) const {
        return {parameters + offsets_[l] + out_planes(l) * patch(l), out_planes(l)};
    }

    /// Orthogonal weights scaled by `gain` (each kernel bank as an out x C k k matrix, as
    /// PyTorch's orthogonal_ treats a conv weight), zero biases, layer by layer.
    void init_orthogonal(T* parameters, Rng& rng, T gain) const;

    /// Multiply-adds of one forward pass for `batch` samples, times 2 (FLOPs).
    double forward_flops(Eigen::Index batch) const {
        double flops = 0;
        for (int l = 0; l < layer_count(); ++l)
            if (is_conv(l))
                flops += 2.0 * static_cast<double>(out_planes(l)) *
                         static_cast<double>(patch(l)) * static_cast<double>(cells(l)) *
                         static_cast<double>(batch);
        return flops;
    }

    /// Forward pass: `input` (input_size() x batch) into `output` (output_size() x batch,
    /// resized when needed). Keeps what backward() needs in `ws`.
    void forward(const T* parameters, const Eigen::Ref<const Matrix>& input, Matrix& output,
                 Workspace& ws) const;

    /// Backward pass after forward() on `ws`: `output` is what that forward wrote and
    /// `d_loss_d_output` (output_size() x batch) the loss's gradient for it. Writes (or, with
    /// `overwrite` false, adds) d_loss_d_parameters into `gradients` (parameter_count()
    /// values, the parameters' layout); with `d_loss_d_input` given, also the gradient for
    /// the trunk's input (resized to input_size() x batch).
    void backward(const T* parameters, T* gradients, const Matrix& output,
                  const Eigen::Ref<const Matrix>& d_loss_d_output, Workspace& ws, bool overwrite,
                  Matrix* d_loss_d_input = nullptr) const;

    /// Same layers on the same grid.
    bool operator==(const BasicConvStack& other) const {
        return layers_ == other.layers_ && input_shape() == other.input_shape();
    }

    /// "27 x 10 x 10 -> conv16k3 -> conv32k3 -> 32 x 6 x 6", for messages.
    std::string describe() const {
        if (empty()) return "no conv trunk";
        std::string s = input_shape().describe();
        for (const ConvLayer& layer : layers_) s += " -> " + layer.describe();
        return s + " -> " + output_shape().describe();
    }

private:
    bool is_conv(std::size_t l) const { return layers_[l].kind == ConvLayer::Kind::conv; }
    bool is_conv(int l) const { return is_conv(static_cast<std::size_t>(l)); }
    const GridShape& in_shape(int l) const { return shapes_[static_cast<std::size_t>(l)]; }
    Eigen::Index out_planes(int l) const { return output_shape(l).channels; }
    Eigen::Index kernel(int l) const { return layers_[static_cast<std::size_t>(l)].kernel; }
    // values of one receptive field: C k k
    Eigen::Index patch(std::size_t l) const {
        const Eigen::Index k = layers_[l].kernel;
        return Eigen::Index{shapes_[l].channels} * k * k;
    }
    Eigen::Index patch(int l) const { return patch(static_cast<std::size_t>(l)); }
    // output cells per plane: H' W'
    Eigen::Index cells(int l) const {
        return Eigen::Index{output_shape(l).height} * output_shape(l).width;
    }
    // samples per im2col group of convolution l
    Eigen::Index group_size(int l) const {
        return std::max<Eigen::Index>(1, group_budget / (patch(l) * cells(l)));
    }

    static void resize(Matrix& m, Eigen::Index rows, Eigen::Index cols) {
        if (m.rows() != rows || m.cols() != cols) m.resize(rows, cols);
    }

    // `storage` as a rows x cols matrix, grown (never shrunk) to hold it.
    static Eigen::Map<Matrix> view(VectorOf<T>& storage, Eigen::Index rows, Eigen::Index cols) {
        if (storage.size() < rows * cols) storage.resize(rows * cols);
        return {storage.data(), rows, cols};
    }

    void prepare(Workspace& ws, Eigen::Index batch) const {
        const std::size_t n = layers_.size();
        ws.inputs.resize(n);
        ws.deltas.resize(n);
        ws.pool_argmax.resize(n);
        for (std::size_t l = 0; l < n; ++l) resize(ws.inputs[l], shapes_[l].size(), batch);
    }

    // Blocks of a group's g samples for the team: each block's im2col, products and copies
    // run in one chunk, on its own rows of the group's buffers.
    detail::ConvBlocks sample_blocks(int l, Eigen::Index g) const {
        return detail::ConvBlocks(g, static_cast<double>(out_planes(l) * patch(l) * cells(l)) * g,
                                  1);
    }

    // Copies the receptive fields of samples [b0 + s0, b0 + s1) of `in` into their rows of
    // `columns` (sample s's cells are rows s H'W' to (s + 1) H'W' - 1; column (c k + dy) k + dx
    // holds each cell's value of plane c at offset (dy, dx)): a row of the grid, shifted,
    // is a run of W' consecutive entries.
    void im2col(int l, const Matrix& in, Eigen::Index b0, Eigen::Index s0, Eigen::Index s1,
                Eigen::Map<Matrix>& columns) const {
        const GridShape& s = in_shape(l);
        const GridShape o = output_shape(l);
        const Eigen::Index k = kernel(l), n = cells(l), ld = columns.rows();
        for (Eigen::Index b = s0; b < s1; ++b) {
            const T* x = in.col(b0 + b).data();
            for (int ch = 0; ch < s.channels; ++ch)
                for (Eigen::Index dy = 0; dy < k; ++dy)
                    for (Eigen::Index dx = 0; dx < k; ++dx) {
                        T* dst = columns.data() + ((ch * k + dy) * k + dx) * ld + b * n;
                        const T* src = x + (Eigen::Index{ch} * s.height + dy) * s.width + dx;
                        for (int y = 0; y < o.height; ++y, dst += o.width, src += s.width)
                            for (int i = 0; i < o.width; ++i) dst[i] = src[i];
                    }
        }
    }

    // The inverse of im2col for d_loss_d_columns (`column_deltas`, the same layout): every
    // input cell gets the sum of the entries copied from it (receptive fields overlap).
    void col2im(int l, Matrix& d_in, Eigen::Index b0, Eigen::Index s0, Eigen::Index s1,
                const Eigen::Map<Matrix>& column_deltas) const {
        const GridShape& s = in_shape(l);
        const GridShape o = output_shape(l);
        const Eigen::Index k = kernel(l), n = cells(l), ld = column_deltas.rows();
        for (Eigen::Index b = s0; b < s1; ++b) {
            T* x = d_in.col(b0 + b).data();
            std::fill_n(x, s.size(), T(0));
            for (int ch = 0; ch < s.channels; ++ch)
                for (Eigen::Index dy = 0; dy < k; ++dy)
                    for (Eigen::Index dx = 0; dx < k; ++dx) {
                        const T* src =
                            column_deltas.data() + ((ch * k + dy) * k + dx) * ld + b * n;
                        T* dst = x + (Eigen::Index{ch} * s.height + dy) * s.width + dx;
                        for (int y = 0; y < o.height; ++y, src += o.width, dst += s.width)
                            for (int i = 0; i < o.width; ++i) dst[i] += src[i];
                    }
        }
    }

    // z (ws.planes: group cells x out, row s H'W' + p, column o) = columns W^T: each output
    // plane of a sample is a run of H'W' entries of a column, as the output's layout has it.
    void conv_forward(const T* parameters, int l, const Matrix& in, Matrix& out,
                      Workspace& ws) const;

    void conv_backward(const T* parameters, T* gradients, int l, const Matrix& out,
                       const Eigen::Ref<const Matrix>& d_out, Matrix* d_in, Workspace& ws) const;

    void pool_forward(int l, const Matrix& in, Matrix& out, Workspace& ws) const;

    // out = max of a window  =>  d_loss_d_in is d_loss_d_out at the window's maximum, 0 at
    // its other cells (and at a dropped odd row or column)
    void pool_backward(int l, const Eigen::Ref<const Matrix>& d_out, Matrix& d_in,
                       Workspace& ws) const;

    std::vector<ConvLayer> layers_;
    std::vector<GridShape> shapes_;       // [0] the input, [l + 1] layer l's output
    std::vector<Eigen::Index> offsets_;   // start of each layer's parameters; back() the count
};

template <class T>
void BasicConvStack<T>::init_orthogonal(T* parameters, Rng& rng, T gain) const {
    for (int l = 0; l < layer_count(); ++l) {
        if (!is_conv(l)) continue;
        Eigen::Map<Matrix>(parameters + offsets_[l], out_planes(l), patch(l)) =
            random_orthogonal<T>(out_planes(l), patch(l), rng) * gain;
        Eigen::Map<VectorOf<T>>(parameters + offsets_[l] + out_planes(l) * patch(l),
                                out_planes(l))
            .setZero();
    }
}

template <class T>
void BasicConvStack<T>::forward(const T* parameters, const Eigen::Ref<const Matrix>& input,
                                Matrix& output, Workspace& ws) const {
    if (input.rows() != input_size())
        throw std::invalid_argument("conv trunk: input has " + std::to_string(input.rows()) +
                                    " rows, the grid " + input_shape().describe() +
                                    " has " + std::to_string(input_size()));
    const Eigen::Index batch = input.cols();
    prepare(ws, batch);
    resize(output, output_size(), batch);
    ws.inputs[0] = input;
    for (int l = 0; l < layer_count(); ++l) {
        Matrix& out = l + 1 < layer_count() ? ws.inputs[static_cast<std::size_t>(l) + 1]
                                            : output;
        if (is_conv(l))
            conv_forward(parameters, l, ws.inputs[static_cast<std::size_t>(l)], out, ws);
        else
            pool_forward(l, ws.inputs[static_cast<std::size_t>(l)], out, ws);
    }
}

template <class T>
void BasicConvStack<T>::backward(const T* parameters, T* gradients, const Matrix& output,
                                 const Eigen::Ref<const Matrix>& d_loss_d_output, Workspace& ws,
                                 bool overwrite, Matrix* d_loss_d_input) const {
    const Eigen::Index batch = d_loss_d_output.cols();
    if (ws.inputs.size() != layers_.size() || ws.inputs[0].cols() != batch ||
        d_loss_d_output.rows() != output_size() || output.cols() != batch)
        throw std::invalid_argument(
            "conv trunk backward: output gradient is " +
            std::to_string(d_loss_d_output.rows()) + " x " + std::to_string(batch) +
            ", expected " + std::to_string(output_size()) +
            " x the batch of the last forward() on this workspace");
    if (overwrite)
        Eigen::Map<VectorOf<T>>(gradients, parameter_count()).setZero();
    for (int l = layer_count() - 1; l >= 0; --l) {
        const auto li = static_cast<std::size_t>(l);
        const Eigen::Ref<const Matrix> d_out =
            l + 1 == layer_count() ? d_loss_d_output
                                   : Eigen::Ref<const Matrix>(ws.deltas[li + 1]);
        const Matrix& out = l + 1 == layer_count() ? output : ws.inputs[li + 1];
        Matrix* d_in = l > 0 ? &ws.deltas[li] : d_loss_d_input;
        if (d_in != nullptr) resize(*d_in, shapes_[li].size(), batch);
        if (is_conv(l))
            conv_backward(parameters, gradients, l, out, d_out, d_in, ws);
        else if (d_in != nullptr)  // a pool has no parameters: only the input gradient
            pool_backward(l, d_out, *d_in, ws);
    }
}

template <class T>
void BasicConvStack<T>::conv_forward(const T* parameters, int l, const Matrix& in, Matrix& out,
                                     Workspace& ws) const {
    const Eigen::Index batch = in.cols(), n = cells(l), planes = out_planes(l);
    const Eigen::Index group = group_size(l);
    const auto w = weight(parameters, l);
    const auto b = bias(parameters, l);
    for (Eigen::Index b0 = 0; b0 < batch; b0 += group) {
        const Eigen::Index g = std::min(group, batch - b0);
        auto columns = view(ws.columns, g * n, patch(l));
        auto z = view(ws.planes, g * n, planes);
        const detail::ConvBlocks blocks = sample_blocks(l, g);
        run_chunks(ws.team, blocks.count, [&](int c) {
            const Eigen::Index s0 = blocks.begin(c), s1 = s0 + blocks.size(c);
            im2col(l, in, b0, s0, s1, columns);
            // z = W field + b for every cell, out = relu(z)
            z.middleRows(s0 * n, (s1 - s0) * n).noalias() =
                columns.middleRows(s0 * n, (s1 - s0) * n) * w.transpose();
            for (Eigen::Index s = s0; s < s1; ++s)
                for (Eigen::Index o = 0; o < planes; ++o)
                    out.col(b0 + s).segment(o * n, n) =
                        (z.col(o).segment(s * n, n).array() + b(o))
                            .cwiseMax(T(0))
                            .matrix();
        });
    }
}

template <class T>
void BasicConvStack<T>::conv_backward(const T* parameters, T* gradients, int l, const Matrix& out,
                                      const Eigen::Ref<const Matrix>& d_out, Matrix* d_in,
                                      Workspace& ws) const {
    const Eigen::Index batch = d_out.cols(), n = cells(l), planes = out_planes(l);
    const Eigen::Index p = patch(l), group = group_size(l);
    const auto w = weight(parameters, l);
    Eigen::Map<Matrix> d_loss_d_weight(gradients + offsets_[l], planes, p);
    Eigen::Map<VectorOf<T>> d_loss_d_bias(gradients + offsets_[l] + planes * p, planes);
    const Matrix& in = ws.inputs[static_cast<std::size_t>(l)];
    for (Eigen::Index b0 = 0; b0 < batch; b0 += group) {
        const Eigen::Index g = std::min(group, batch - b0);
        auto columns = view(ws.columns, g * n, p);
        auto d_loss_d_z = view(ws.planes, g * n, planes);
        const detail::ConvBlocks blocks = sample_blocks(l, g);
        run_chunks(ws.team, blocks.count, [&](int c) {
            const Eigen::Index s0 = blocks.begin(c), s1 = s0 + blocks.size(c);
            // out = relu(z)  =>  d_loss_d_z = d_loss_d_out where out > 0, else 0 (in the
            // forward product's layout)
            for (Eigen::Index s = s0; s < s1; ++s)
                for (Eigen::Index o = 0; o < planes; ++o) {
                    const auto y = out.col(b0 + s).segment(o * n, n).array();
                    d_loss_d_z.col(o).segment(s * n, n) =
                        (y > T(0)).select(d_out.col(b0 + s).segment(o * n, n).array(), T(0))
                            .matrix();
                }
            im2col(l, in, b0, s0, s1, columns);  // the fields again, cheaper than keeping them
        });
        // z = W field + b  =>  d_loss_d_b = sum over (sample, cell) of d_loss_d_z, and
        // d_loss_d_W = d_loss_d_z^T columns, split over W's columns (the fields' values)
        d_loss_d_bias += d_loss_d_z.colwise().sum().transpose();
        const detail::ConvBlocks fields(p, static_cast<double>(planes * p) * g * n, 8);
        run_chunks(ws.team, fields.count, [&](int c) {
            d_loss_d_weight.middleCols(fields.begin(c), fields.size(c)).noalias() +=
                d_loss_d_z.transpose() * columns.middleCols(fields.begin(c), fields.size(c));
        });
        if (d_in == nullptr) continue;
        // d_loss_d_columns = d_loss_d_z W; each entry goes back to the input cell it was
        // copied from (col2im)
        auto column_deltas = view(ws.column_deltas, g * n, p);
        run_chunks(ws.team, blocks.count, [&](int c) {
            const Eigen::Index s0 = blocks.begin(c), s1 = s0 + blocks.size(c);
            column_deltas.middleRows(s0 * n, (s1 - s0) * n).noalias() =
                d_loss_d_z.middleRows(s0 * n, (s1 - s0) * n) * w;
            col2im(l, *d_in, b0, s0, s1, column_deltas);
        });
    }
}

template <class T>
void BasicConvStack<T>::pool_forward(int l, const Matrix& in, Matrix& out, Workspace& ws) const {
    const GridShape& s = in_shape(l);
    const GridShape o = output_shape(l);
    auto& argmax = ws.pool_argmax[static_cast<std::size_t>(l)];
    if (argmax.rows() != out.rows() || argmax.cols() != out.cols())
        argmax.resize(out.rows(), out.cols());
    const Eigen::Index batch = in.cols();
    const detail::ConvBlocks blocks(batch, static_cast<double>(s.size()) * batch, 1);
    run_chunks(ws.team, blocks.count, [&](int c) {
        for (Eigen::Index b = blocks.begin(c); b < blocks.begin(c) + blocks.size(c); ++b) {
            const T* x = in.col(b).data();
            Eigen::Index i = 0;
            for (int ch = 0; ch < o.channels; ++ch)
                for (int y = 0; y < o.height; ++y)
                    for (int xo = 0; xo < o.width; ++xo, ++i) {
                        // the first of equal maxima wins (row-major in the window)
                        const std::int32_t top = static_cast<std::int32_t>(
                            (Eigen::Index{ch} * s.height + 2 * y) * s.width + 2 * xo);
                        std::int32_t best = top;
                        for (const std::int32_t at :
                             {top + 1, top + s.width, top + s.width + 1})
                            if (x[at] > x[best]) best = at;
                        out(i, b) = x[best];
                        argmax(i, b) = best;
                    }
        }
    });
}

template <class T>
void BasicConvStack<T>::pool_backward(int l, const Eigen::Ref<const Matrix>& d_out, Matrix& d_in,
                                      Workspace& ws) const {
    const auto& argmax = ws.pool_argmax[static_cast<std::size_t>(l)];
    const Eigen::Index batch = d_out.cols();
    const detail::ConvBlocks blocks(batch, static_cast<double>(d_in.rows()) * batch, 1);
    run_chunks(ws.team, blocks.count, [&](int c) {
        for (Eigen::Index b = blocks.begin(c); b < blocks.begin(c) + blocks.size(c); ++b) {
            d_in.col(b).setZero();
            for (Eigen::Index i = 0; i < d_out.rows(); ++i) d_in(argmax(i, b), b) = d_out(i, b);
        }
    });
}

/// The float trunk PPO trains.
using ConvStack = BasicConvStack<float>;
/// Buffers of a ConvStack's passes.
using ConvWorkspace = BasicConvWorkspace<float>;

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that uses it.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template class BasicConvStack<float>;
#endif

}  // namespace maskrl
