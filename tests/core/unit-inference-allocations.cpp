// ActorCritic::act_greedy / act_sampled allocate nothing after a thread's first call, counted
// by tests/count_allocations.hpp (operator new and malloc).
#include <doctest/doctest.h>

#include <array>
#include <utility>
#include <vector>

#include "../count_allocations.hpp"
#include "maskrl/policy.hpp"

namespace {
auto& allocations = test_allocations::count;
}  // namespace

TEST_CASE("inference: act_greedy and act_sampled allocate nothing after the first call") {
    using namespace maskrl;
    ActorCritic policy(48, 5, {{64, 64}, {64, 64}, Activation::relu});
    Rng rng(1);
    policy.init(rng);
    std::vector<float> observation(48);
    for (float& v : observation) v = static_cast<float>(rng.normal());
    const Mask<5> mask = Mask<5>::only({0, 2, 3});
    int sum = policy.act_greedy(observation, mask) + policy.act_sampled(observation, mask, rng);
    const long long before = allocations.load();
    for (int k = 0; k < 1000; ++k) {
        observation[static_cast<std::size_t>(k % 48)] += 0.01f;
        sum += policy.act_greedy(observation, mask);
        sum += policy.act_sampled(observation, mask, rng);
    }
    CHECK(allocations.load() == before);
    CHECK(sum >= 0);
    // the counters do see both kinds of allocation
    const long long counted = allocations.load();
    const Matrix eigen_buffer(100, 100);
    CHECK(allocations.load() == counted + 1);
    const std::vector<float> library_buffer(100);
    CHECK(allocations.load() == counted + 2);
    CHECK(eigen_buffer.size() + static_cast<Eigen::Index>(library_buffer.size()) > 0);
}

namespace {

// Allocations while a conv policy of `layers` on `grid` (one hidden layer of `hidden` units,
// 5 actions) acts greedily and its actor passes a batch of `batch` forward and backward,
// `rounds` times, after one warm-up of each on the same workspace.
long long conv_policy_allocations(const maskrl::GridShape& grid,
                                  std::vector<maskrl::ConvLayer> layers, int hidden, int batch,
                                  int rounds) {
    using namespace maskrl;
    const NetworkConfig net{.actor_hidden = {hidden}, .critic_hidden = {hidden},
                            .activation = Activation::relu, .conv = std::move(layers)};
    ActorCritic policy(static_cast<int>(grid.size()), ActionSpace::discrete(5), net, grid);
    Rng rng(2);
    policy.init(rng);
    std::vector<float> observation(static_cast<std::size_t>(grid.size()));
    for (float& v : observation) v = static_cast<float>(rng.normal());
    const Mask<5> mask = Mask<5>::only({1, 2, 4});
    int sum = policy.act_greedy(observation, mask);
    // a training step's passes on a reused workspace
    Mlp& actor = policy.actor();
    Matrix inputs(grid.size(), batch), d_logits(5, batch);
    for (Eigen::Index i = 0; i < inputs.size(); ++i) inputs(i) = static_cast<float>(rng.normal());
    d_logits.setConstant(0.1f);
    MlpWorkspace ws;
    actor.forward(inputs, ws);
    actor.backward(d_logits, ws, GradientMode::overwrite);
    const long long before = allocations.load();
    for (int k = 0; k < rounds; ++k) {
        observation[static_cast<std::size_t>(k % 40)] += 0.01f;
        sum += policy.act_greedy(observation, mask);
        actor.forward(inputs, ws);
        actor.backward(d_logits, ws, GradientMode::overwrite);
    }
    const long long counted = allocations.load() - before;
    CHECK(sum >= 0);
    CHECK(actor.gradient_squared_norm(ws) > 0);
    return counted;
}

}  // namespace

TEST_CASE("inference: a conv policy acts, and a conv network trains, allocating nothing after "
          "the first call") {
    using maskrl::ConvLayer;
    CHECK(conv_policy_allocations(
              {3, 7, 7}, {ConvLayer::conv(8, 3), ConvLayer::maxpool2(), ConvLayer::conv(8, 2)},
              32, 16, 100) == 0);
}

TEST_CASE("inference: a conv policy of harvest 24x24's size allocates nothing on OpenBLAS") {
#if defined(MASKRL_WITH_BLAS)
    using maskrl::ConvLayer;
    // products far above Eigen's stack buffers (128 KiB), whose own kernels would take their
    // packing buffers from the heap on every call (docs/CONCEPTS.md, "Allocations")
    CHECK(conv_policy_allocations({27, 24, 24},
                                  {ConvLayer::conv(16, 3), ConvLayer::maxpool2(),
                                   ConvLayer::conv(32, 2), ConvLayer::maxpool2()},
                                  128, 256, 5) == 0);
#else
    MESSAGE("skipped: built without OpenBLAS (maskrl::blas), whose absence leaves the large "
            "products to Eigen's kernels, which allocate inside them");
#endif
}
