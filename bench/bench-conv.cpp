// Benchmarks of the conv trunks of the harvest study's networks (batch 256), each against the
// GEMM ceiling: the same matrix products as plain Eigen products on the same shapes (the same
// FLOPs), timed in the same run. The trunk adds im2col, col2im, the bias, the ReLU and the
// transposes into channel-major columns around those products; the ratio says what they cost.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <maskrl/conv.hpp>

#include "bench_data.hpp"

using namespace maskrl;

namespace {

constexpr Eigen::Index conv_batch = 256;

using bench_data::random_matrix;

// One trunk with its input, its output gradient, and the products of its passes as operands
// of plain GEMMs.
struct ConvCase {
    ConvCase(GridShape grid, std::vector<ConvLayer> layers)
        : trunk(grid, std::move(layers)),
          parameters(random_matrix(trunk.parameter_count(), 1, 1)),
          gradients(trunk.parameter_count()),
          input(random_matrix(trunk.input_size(), conv_batch, 2)),
          d_output(random_matrix(trunk.output_size(), conv_batch, 3)) {
        parameters *= 0.1f;
        Rng rng(4);
        trunk.init_orthogonal(parameters.data(), rng, 1.4f);
        trunk.forward(parameters.data(), input, output, ws);
        GridShape in = trunk.input_shape();
        for (int l = 0; l < trunk.layer_count(); ++l) {
            const ConvLayer& layer = trunk.layers()[static_cast<std::size_t>(l)];
            const GridShape out = trunk.output_shape(l);
            if (layer.kind == ConvLayer::Kind::conv) {
                // the im2col columns (batch H' W' x C k k) times W^T (W: out x C k k)
                const Eigen::Index patch = Eigen::Index{in.channels} * layer.kernel * layer.kernel;
                const Eigen::Index cells = conv_batch * out.height * out.width;
                Gemm g{random_matrix(out.channels, patch, 10 + l),
                       random_matrix(cells, patch, 20 + l),
                       random_matrix(cells, out.channels, 30 + l), {}, {}, {}, l > 0};
                g.product.resize(cells, out.channels);
                g.weight_gradient.resize(out.channels, patch);
                g.column_gradient.resize(cells, patch);
                gemms.push_back(std::move(g));
            }
            in = out;
        }
    }

    void forward() { trunk.forward(parameters.data(), input, output, ws); }
    void backward() {
        trunk.backward(parameters.data(), gradients.data(), output, d_output, ws, true);
    }
    // forward's products: columns W^T
    void forward_gemms() {
        for (Gemm& g : gemms) g.product.noalias() = g.columns * g.weight.transpose();
    }
    // backward's: d_W = d_Z^T columns, and d_columns = d_Z W where an input gradient is
    // needed (every convolution but the first)
    void backward_gemms() {
        for (Gemm& g : gemms) {
            g.weight_gradient.noalias() = g.d_planes.transpose() * g.columns;
            if (g.input_gradient) g.column_gradient.noalias() = g.d_planes * g.weight;
        }
    }
    double forward_flops() const { return trunk.forward_flops(conv_batch); }
    double backward_flops() const {
        double flops = 0;
        for (const Gemm& g : gemms)
            flops += 2.0 * static_cast<double>(g.weight.size()) *
                     static_cast<double>(g.columns.rows()) * (g.input_gradient ? 2 : 1);
        return flops;
    }

    struct Gemm {
        Matrix weight, columns, d_planes, product, weight_gradient, column_gradient;
        bool input_gradient = false;
    };
    ConvStack trunk;
    Vector parameters, gradients;
    Matrix input, output, d_output;
    ConvWorkspace ws;
    std::vector<Gemm> gemms;
};

// Seconds per call of f: the best of 5 rounds of calls lasting 0.2 s or more each.
template <class F>
double seconds_per_call(F&& f) {
    using Clock = std::chrono::steady_clock;
    double best = 1e30;
    for (int round = 0; round < 5; ++round) {
        int calls = 0;
        const auto start = Clock::now();
        double elapsed = 0;
        do {
            f();
            ++calls;
            elapsed = std::chrono::duration<double>(Clock::now() - start).count();
        } while (elapsed < 0.2);
        best = std::min(best, elapsed / calls);
    }
    return best;
}

// Times the trunk's pass and the ceiling's products alternately in this run and prints both
// rates and their ratio; Catch2's BENCHMARKs of both follow, for the reports.
template <class Pass, class Ceiling>
void compare(const std::string& name, double flops, Pass&& pass, Ceiling&& ceiling) {
    const double trunk_s = seconds_per_call(pass), ceiling_s = seconds_per_call(ceiling);
    std::printf("%-26s %7.2f GFLOP/s  %8.3f ms | GEMM ceiling %7.2f GFLOP/s  %8.3f ms | "
                "ratio %.2f\n",
                name.c_str(), flops / trunk_s * 1e-9, trunk_s * 1e3, flops / ceiling_s * 1e-9,
                ceiling_s * 1e3, ceiling_s / trunk_s);
    BENCHMARK(name.c_str()) { pass(); };
    const std::string gemm_name = "gemm/" + name;
    BENCHMARK(gemm_name.c_str()) { ceiling(); };
}

void bench_conv(const char* shape, GridShape grid, std::vector<ConvLayer> layers) {
    ConvCase c(grid, std::move(layers));
    compare(std::string("conv/forward/") + shape, c.forward_flops(), [&] { c.forward(); },
            [&] { c.forward_gemms(); });
    compare(std::string("conv/backward/") + shape, c.backward_flops(), [&] { c.backward(); },
            [&] { c.backward_gemms(); });
}

}  // namespace

// The harvest study's networks: 10 x 10 and 16 x 16 maps through Conv(27 -> 16, k3) then
// Conv(16 -> 32, k3); the 4 x 4 map through Conv(27 -> 16, k2).
TEST_CASE("conv/10x10") {
    bench_conv("10x10", {27, 10, 10}, {ConvLayer::conv(16, 3), ConvLayer::conv(32, 3)});
}

TEST_CASE("conv/16x16") {
    bench_conv("16x16", {27, 16, 16}, {ConvLayer::conv(16, 3), ConvLayer::conv(32, 3)});
}

TEST_CASE("conv/4x4") { bench_conv("4x4", {27, 4, 4}, {ConvLayer::conv(16, 2)}); }
