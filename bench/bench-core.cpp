// Benchmarks of the generic parts: masked sampling, the paper's MLPs, the matrix-product
// ceiling they are held against.
#define CATCH_CONFIG_ENABLE_BENCHMARKING
#include <catch2/catch.hpp>

#include <maskrl/envs/nav/learner.hpp>
#include <maskrl/maskrl.hpp>

#include "bench_threads.hpp"

#include "bench_data.hpp"

using namespace maskrl;

namespace {

constexpr int batch = 64;
constexpr int nav_observation_size = 48;

using bench_data::random_matrix;

Mlp paper_net(const std::vector<int>& hidden, int outputs) {
    std::vector<int> sizes{nav_observation_size};
    sizes.insert(sizes.end(), hidden.begin(), hidden.end());
    sizes.push_back(outputs);
    Mlp net(sizes, Activation::relu);
    Rng rng(1);
    net.init_orthogonal(rng, std::sqrt(2.0f), 1.0f);
    return net;
}

void sample_batch(MaskedCategorical& dist, const Matrix& logits, const MaskMatrix& mask, Rng& rng,
                  std::vector<int>& out) {
    dist.compute(logits, mask);
    for (int b = 0; b < batch; ++b) out[b] = dist.sample(b, rng);
}

}  // namespace

TEST_CASE("dist/sample/masked") {
    const Matrix logits = random_matrix(5, batch, 2);
    MaskMatrix mask = MaskMatrix::Constant(5, batch, true);
    for (int b = 0; b < batch; ++b) mask(b % 4, b) = false;
    MaskedCategorical dist;
    Rng rng(3);
    std::vector<int> out(batch);
    BENCHMARK("dist/sample/masked") {
        sample_batch(dist, logits, mask, rng, out);
        return out[0];
    };
}

TEST_CASE("dist/sample/unmasked") {
    const Matrix logits = random_matrix(5, batch, 2);
    const MaskMatrix mask = MaskMatrix::Constant(5, batch, true);
    MaskedCategorical dist;
    Rng rng(3);
    std::vector<int> out(batch);
    BENCHMARK("dist/sample/unmasked") {
        sample_batch(dist, logits, mask, rng, out);
        return out[0];
    };
}

// Large spaces: a chess-sized Discrete(4672) with 50 legal moves per sample, and a
// MultiDiscrete([16] x 8) head with half of each component's choices masked, against the same
// shapes unmasked (batch of 64 samples, one action each).
namespace {
void bench_large(const char* name, std::vector<int> nvec, bool masked) {
    int rows = 0;
    for (int n : nvec) rows += n;
    const Matrix logits = random_matrix(rows, batch, 2);
    MaskMatrix mask = MaskMatrix::Constant(rows, batch, true);
    if (masked) {
        Rng pick(4);
        for (int b = 0; b < batch; ++b) {
            if (nvec.size() == 1) {  // 50 legal of the Discrete space
                mask.col(b).setConstant(false);
                while (mask.col(b).count() < 50) mask(static_cast<Eigen::Index>(pick.below(rows)), b) = true;
            } else {  // every other choice of each component
                for (int r = 0; r < rows; r += 2) mask(r + static_cast<int>(pick.below(2)), b) = false;
            }
        }
    }
    MaskedCategorical dist;
    Rng rng(3);
    std::vector<int> out(batch * nvec.size());
    BENCHMARK(name) {
        dist.compute(logits, mask, nvec);
        for (int b = 0; b < batch; ++b)
            dist.sample(b, rng, std::span<int>(out).subspan(b * nvec.size(), nvec.size()));
        return out[0];
    };
}
}  // namespace

TEST_CASE("dist/sample/discrete-4672-masked") {
    bench_large("dist/sample/discrete-4672-masked", {4672}, true);
}
TEST_CASE("dist/sample/discrete-4672-unmasked") {
    bench_large("dist/sample/discrete-4672-unmasked", {4672}, false);
}
TEST_CASE("dist/sample/multidiscrete-16x8-masked") {
    bench_large("dist/sample/multidiscrete-16x8-masked", std::vector<int>(8, 16), true);
}
TEST_CASE("dist/sample/multidiscrete-16x8-unmasked") {
    bench_large("dist/sample/multidiscrete-16x8-unmasked", std::vector<int>(8, 16), false);
}

TEST_CASE("mlp/forward/paper-actor") {
    const Mlp net = paper_net(maskrl::envs::nav::paper_networks().actor_hidden, 5);
    const Matrix x = random_matrix(nav_observation_size, batch, 4);
    MlpWorkspace ws;
    BENCHMARK("mlp/forward/paper-actor") { return net.forward(x, ws)(0, 0); };
}

namespace {

// The paper critic's forward and backward pass over a batch, in float32 or bf16.
void bench_critic_forward(const char* name, Precision precision) {
    Mlp net = paper_net(maskrl::envs::nav::paper_networks().critic_hidden, 1);
    net.set_precision(precision);
    const Matrix x = random_matrix(nav_observation_size, batch, 4);
    MlpWorkspace ws;
    BENCHMARK(name) { return net.forward(x, ws)(0, 0); };
}

void bench_critic_backward(const char* name, Precision precision) {
    Mlp net = paper_net(maskrl::envs::nav::paper_networks().critic_hidden, 1);
    net.set_precision(precision);
    const Matrix x = random_matrix(nav_observation_size, batch, 4);
    const Matrix d_out = random_matrix(1, batch, 5);
    MlpWorkspace ws;
    net.forward(x, ws);
    BENCHMARK(name) {
        net.backward(d_out, ws);
        return net.gradients()(0);
    };
}

// Whether the bf16 cases cannot run here (then says why).
bool bf16_skipped() {
    const std::string why = bf16_unavailable_reason();
    if (!why.empty()) WARN("skipped: " << why);
    return !why.empty();
}

}  // namespace

TEST_CASE("mlp/forward/paper-critic") {
    bench_critic_forward("mlp/forward/paper-critic", Precision::fp32);
}

TEST_CASE("mlp/backward/paper-critic") {
    bench_critic_backward("mlp/backward/paper-critic", Precision::fp32);
}

TEST_CASE("gemm/ceiling") {
    // The critic's largest layer (1024 x 2048) times a batch of 64: the rate Eigen reaches on a
    // plain product of that shape, which the MLP passes are compared against.
    const Matrix w = random_matrix(1024, 2048, 6);
    const Matrix x = random_matrix(2048, batch, 7);
    Matrix y(1024, batch);
    BENCHMARK("gemm/ceiling") {
        y.noalias() = w * x;
        return y(0, 0);
    };
}

// The critic's passes and the ceiling with bf16 products (oneDNN: bf16 operands, float32
// accumulation), one thread; skipped where bf16 is unavailable.
TEST_CASE("mlp/forward/paper-critic-bf16") {
    if (!bf16_skipped()) bench_critic_forward("mlp/forward/paper-critic-bf16", Precision::bf16);
}

TEST_CASE("mlp/backward/paper-critic-bf16") {
    if (!bf16_skipped()) bench_critic_backward("mlp/backward/paper-critic-bf16", Precision::bf16);
}

#ifdef MASKRL_HAS_DNNL_BACKEND
TEST_CASE("gemm/ceiling-bf16") {
    if (bf16_skipped()) return;
    // gemm/ceiling's product (1024 x 2048 times 64 columns) on oneDNN in bf16
    const Matrix w = random_matrix(1024, 2048, 6);
    const Matrix x = random_matrix(2048, batch, 7);
    std::vector<std::uint16_t> w16(static_cast<std::size_t>(w.size())),
        x16(static_cast<std::size_t>(x.size()));
    for (Eigen::Index i = 0; i < w.size(); ++i) w16[static_cast<std::size_t>(i)] = to_bf16(w(i));
    for (Eigen::Index i = 0; i < x.size(); ++i) x16[static_cast<std::size_t>(i)] = to_bf16(x(i));
    Matrix y(1024, batch);
    BENCHMARK("gemm/ceiling-bf16") {
        dnnl_backend::gemm_bf16({batch, 1024, 2048, false}, x16.data(), w16.data(), y.data());
        return y(0, 0);
    };
}
#endif

// The same passes with a ThreadTeam of every core (maskrl's own threading: each product split
// into row or column blocks), and the ceiling measured the same way.

TEST_CASE("mlp/forward/paper-critic-team") {
    const Mlp net = paper_net(maskrl::envs::nav::paper_networks().critic_hidden, 1);
    const Matrix x = random_matrix(nav_observation_size, batch, 4);
    ThreadTeam team(bench_threads());
    MlpWorkspace ws;
    ws.team = &team;
    BENCHMARK("mlp/forward/paper-critic-team") { return net.forward(x, ws)(0, 0); };
}

TEST_CASE("mlp/backward/paper-critic-team") {
    Mlp net = paper_net(maskrl::envs::nav::paper_networks().critic_hidden, 1);
    const Matrix x = random_matrix(nav_observation_size, batch, 4);
    const Matrix d_out = random_matrix(1, batch, 5);
    ThreadTeam team(bench_threads());
    MlpWorkspace ws;
    ws.team = &team;
    net.forward(x, ws);
    BENCHMARK("mlp/backward/paper-critic-team") {
        net.backward(d_out, ws, GradientMode::overwrite);
        return net.gradients()(0);
    };
}

TEST_CASE("gemm/ceiling-team") {
    const Matrix w = random_matrix(1024, 2048, 6);
    const Matrix x = random_matrix(2048, batch, 7);
    Matrix y(1024, batch);
    ThreadTeam team(bench_threads());
    const int parts = 2 * team.size();
    BENCHMARK("gemm/ceiling-team") {
        team.parallel_for(parts, [&](int c) {
            const Eigen::Index r0 = 1024 * c / parts, r1 = 1024 * (c + 1) / parts;
            y.middleRows(r0, r1 - r0).noalias() = w.middleRows(r0, r1 - r0) * x;
        });
        return y(0, 0);
    };
}

TEST_CASE("adam/paper-critic") {
    // one Adam step over the critic's 2.7 M parameters (memory-bound: seven float streams)
    Mlp net = paper_net(maskrl::envs::nav::paper_networks().critic_hidden, 1);
    net.gradients().setConstant(1e-3f);
    AdamState state;
    state.reset(net.parameters().size());
    BENCHMARK("adam/paper-critic") {
        adam_step(net.parameters(), net.gradients(), state, 1e-6f, AdamConfig{}, 0.5f);
        return net.parameters()(0);
    };
}

TEST_CASE("adam/paper-critic-team") {
    Mlp net = paper_net(maskrl::envs::nav::paper_networks().critic_hidden, 1);
    net.gradients().setConstant(1e-3f);
    AdamState state;
    state.reset(net.parameters().size());
    ThreadTeam team(bench_threads());
    BENCHMARK("adam/paper-critic-team") {
        adam_step(net.parameters(), net.gradients(), state, 1e-6f, AdamConfig{}, 0.5f, &team);
        return net.parameters()(0);
    };
}

// One action for one observation from [64, 64] networks, as a deployed agent calls it (sb3's
// `predict`, with and without a mask).
namespace {
void bench_act(const char* name, bool masked) {
    ActorCritic policy(nav_observation_size, 5, {{64, 64}, {64, 64}, Activation::relu});
    Rng rng(8);
    policy.init(rng);
    const Matrix obs = random_matrix(nav_observation_size, 1, 9);
    MaskMatrix mask = MaskMatrix::Constant(5, 1, true);
    if (masked) mask(2, 0) = false;
    std::vector<int> action;
    BENCHMARK(name) {
        policy.act(obs, mask, rng, false, action);
        return action[0];
    };
}
}  // namespace

TEST_CASE("policy/act/masked-small") { bench_act("policy/act/masked-small", true); }
TEST_CASE("policy/act/unmasked-small") { bench_act("policy/act/unmasked-small", false); }

// The const one-observation call (ActorCritic::act_greedy): a deployed agent's decision, at
// [64, 64] and at the paper's actor size.
namespace {
void bench_act_greedy(const char* name, NetworkConfig net) {
    ActorCritic policy(nav_observation_size, 5, net);
    Rng rng(8);
    policy.init(rng);
    const Matrix obs = random_matrix(nav_observation_size, 1, 9);
    const std::vector<float> observation(obs.data(), obs.data() + obs.size());
    const Mask<5> mask = Mask<5>::only({0, 1, 3, 4});
    BENCHMARK(name) { return policy.act_greedy(observation, mask); };
}
}  // namespace

TEST_CASE("policy/act-greedy/small") {
    bench_act_greedy("policy/act-greedy/small", {{64, 64}, {64, 64}, Activation::relu});
}
TEST_CASE("policy/act-greedy/paper") {
    bench_act_greedy("policy/act-greedy/paper", maskrl::envs::nav::paper_networks());
}

TEST_CASE("gemm/ceiling-eigen-threads") {
    // The same product with Eigen's own threading over every core. It only threads in a build
    // with OpenMP (cmake -DMASKRL_OPENMP=ON); otherwise it equals gemm/ceiling.
    const Matrix w = random_matrix(1024, 2048, 6);
    const Matrix x = random_matrix(2048, batch, 7);
    Matrix y(1024, batch);
    const int saved = Eigen::nbThreads();
    Eigen::setNbThreads(bench_threads());
    BENCHMARK("gemm/ceiling-eigen-threads") {
        y.noalias() = w * x;
        return y(0, 0);
    };
    Eigen::setNbThreads(saved);
}
