// Conv2d, MaxPool2d(2) and the conv trunk: forward against naive loops, backward against
// finite differences in double, the bits, and conv policies in the trainer, checkpoints,
// evaluation and the C export.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "maskrl/checkpoint.hpp"
#include "maskrl/conv.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/export_c.hpp"
#include "maskrl/mlp.hpp"
#include "maskrl/ppo.hpp"
#include "maskrl/thread_team.hpp"
#include "maskrl/training_state.hpp"
#include "marker_grid.hpp"

using namespace maskrl;

namespace {

using MatrixD = MatrixOf<double>;
using VectorD = VectorOf<double>;

MatrixD normal_matrix(Eigen::Index rows, Eigen::Index cols, Rng& rng) {
    MatrixD m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = rng.normal();
    return m;
}

// Entry (c, y, x) of a channel-major grid column.
double at(const double* column, const GridShape& s, int c, int y, int x) {
    return column[(static_cast<Eigen::Index>(c) * s.height + y) * s.width + x];
}

// The trunk's output by plain loops over every layer (conv + ReLU, or a 2 x 2 max pool).
MatrixD naive_forward(const BasicConvStack<double>& trunk, const VectorD& parameters,
                      const MatrixD& input) {
    MatrixD x = input;
    GridShape s = trunk.input_shape();
    for (int l = 0; l < trunk.layer_count(); ++l) {
        const ConvLayer& layer = trunk.layers()[static_cast<std::size_t>(l)];
        const GridShape o = trunk.output_shape(l);
        MatrixD y(o.size(), x.cols());
        for (Eigen::Index b = 0; b < x.cols(); ++b)
            for (int oc = 0; oc < o.channels; ++oc)
                for (int oy = 0; oy < o.height; ++oy)
                    for (int ox = 0; ox < o.width; ++ox) {
                        double v;
                        if (layer.kind == ConvLayer::Kind::conv) {
                            const auto w = trunk.weight(parameters.data(), l);
                            const int k = layer.kernel;
                            v = trunk.bias(parameters.data(), l)(oc);
                            for (int c = 0; c < s.channels; ++c)
                                for (int dy = 0; dy < k; ++dy)
                                    for (int dx = 0; dx < k; ++dx)
                                        v += w(oc, (c * k + dy) * k + dx) *
                                             at(x.col(b).data(), s, c, oy + dy, ox + dx);
                            v = std::max(v, 0.0);
                        } else {
                            v = at(x.col(b).data(), s, oc, 2 * oy, 2 * ox);
                            for (int d = 1; d < 4; ++d)
                                v = std::max(v, at(x.col(b).data(), s, oc, 2 * oy + d / 2,
                                                   2 * ox + d % 2));
                        }
                        y((static_cast<Eigen::Index>(oc) * o.height + oy) * o.width + ox, b) = v;
                    }
        x = std::move(y);
        s = o;
    }
    return x;
}

VectorD random_parameters(const BasicConvStack<double>& trunk, Rng& rng) {
    VectorD p(trunk.parameter_count());
    for (Eigen::Index i = 0; i < p.size(); ++i) p(i) = 0.4 * rng.normal();
    return p;
}

// loss = sum(R .* trunk(x)) for a fixed random R, so d_loss_d_output = R
double trunk_loss(const BasicConvStack<double>& trunk, const VectorD& p, const MatrixD& x,
                  const MatrixD& r) {
    BasicConvWorkspace<double> ws;
    MatrixD out;
    trunk.forward(p.data(), x, out, ws);
    return (out.array() * r.array()).sum();
}

struct TrunkCase {
    const char* name;
    GridShape grid;
    std::vector<ConvLayer> layers;
};

const std::vector<TrunkCase>& trunk_cases() {
    static const std::vector<TrunkCase> cases = {
        {"1 plane, k3", {1, 5, 6}, {ConvLayer::conv(2, 3)}},
        {"3 planes, k2", {3, 4, 4}, {ConvLayer::conv(4, 2)}},
        {"k3 then k3", {2, 7, 6}, {ConvLayer::conv(3, 3), ConvLayer::conv(2, 3)}},
        {"k3, pool of an odd grid", {3, 7, 9}, {ConvLayer::conv(4, 3), ConvLayer::maxpool2()}},
        {"the 24x24 stack, smaller", {2, 11, 11},
         {ConvLayer::conv(3, 3), ConvLayer::maxpool2(), ConvLayer::conv(4, 2),
          ConvLayer::maxpool2()}},
        {"pool first", {2, 5, 5}, {ConvLayer::maxpool2(), ConvLayer::conv(3, 1)}},
    };
    return cases;
}

}  // namespace

TEST_CASE("conv: shapes, and layers that do not fit their grid are refused by name") {
    const ConvStack trunk({27, 10, 10}, {ConvLayer::conv(16, 3), ConvLayer::conv(32, 3)});
    CHECK(trunk.output_shape() == GridShape{32, 6, 6});
    CHECK(trunk.parameter_count() == 16 * (27 * 9 + 1) + 32 * (16 * 9 + 1));
    CHECK(ConvStack({27, 24, 24}, {ConvLayer::conv(16, 3), ConvLayer::maxpool2(),
                                   ConvLayer::conv(32, 2), ConvLayer::maxpool2()})
              .output_shape() == GridShape{32, 5, 5});  // 22 -> 11 -> 10 -> 5
    CHECK_THROWS_WITH_AS(ConvStack({27, 4, 4}, {ConvLayer::conv(16, 2), ConvLayer::conv(8, 4)}),
                         doctest::Contains("conv trunk layer 1: conv8k4 on a grid of 16 x 3 x 3: "
                                           "the kernel must be 1 to min(H, W) = 3"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(ConvStack({2, 3, 1}, {ConvLayer::maxpool2()}),
                         doctest::Contains("a 2 x 2 pool needs at least 2 rows and 2 columns"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(ConvStack({2, 3, 3}, {ConvLayer::conv(0, 1)}),
                         doctest::Contains("ConvLayer.out_channels = 0"), std::invalid_argument);
    // the kernel's own limit, which PpoConfig::validate and checkpoints hold too
    CHECK_THROWS_WITH_AS(ConvStack({1, 100, 100}, {ConvLayer::conv(8, 65)}),
                         doctest::Contains("ConvLayer.kernel = 65, expected 1 to 64"),
                         std::invalid_argument);
    CHECK_NOTHROW(ConvStack({1, 100, 100}, {ConvLayer::conv(8, 64)}));
}

TEST_CASE("conv: a network whose trunk is larger than this process may hold is refused by name") {
    // 4096 planes of 64 x 64 kernels on 4096 planes: 6.9e10 weights, about 550 GB with their
    // gradients; the trunk alone is within every per-layer limit
    const ConvStack trunk({4096, 64, 64}, {ConvLayer::conv(4096, 64)});
    CHECK(trunk.parameter_count() == 4096LL * (4096LL * 64 * 64 + 1));
    CHECK_THROWS_WITH_AS(Mlp({4096, 5}, Activation::relu, trunk),
                         doctest::Contains("Mlp (conv trunk "), std::invalid_argument);
    CHECK_THROWS_WITH_AS(Mlp({4096, 5}, Activation::relu, trunk),
                         doctest::Contains("6.872e+10 parameters need 550 GB with their "
                                           "gradients"),
                         std::invalid_argument);
    // built as users build it, from a NetworkConfig and the environment's grid
    NetworkConfig net;
    net.conv = {ConvLayer::conv(4096, 64)};
    CHECK_THROWS_WITH_AS(ActorCritic(4096 * 64 * 64, ActionSpace::discrete(5), net,
                                     GridShape{4096, 64, 64}),
                         doctest::Contains("parameters need 550 GB"), std::invalid_argument);
}

TEST_CASE("conv: a trunk whose grids exceed 2^24 values is refused, built or read from a file") {
    CHECK_THROWS_WITH_AS(ConvStack({257, 4096, 4096}, {ConvLayer::maxpool2()}),
                         doctest::Contains("the grid 257 x 4096 x 4096 has 4311744512 values, "
                                           "at most 16777216"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(ConvStack({1, 64, 64}, {ConvLayer::conv(4097, 1)}),
                         doctest::Contains("out_channels"), std::invalid_argument);
    CHECK_THROWS_WITH_AS(ConvStack({1, 65, 64}, {ConvLayer::conv(4096, 1), ConvLayer::maxpool2()}),
                         doctest::Contains("conv trunk layer 0 writes 4096 x 65 x 64, 17039360 "
                                           "values, at most 16777216"),
                         std::invalid_argument);
    CHECK_NOTHROW(ConvStack({1, 64, 64}, {ConvLayer::conv(4096, 1)}));  // 2^24 exactly
    // a crafted "actor.conv": the grid's size used to be narrowed to int (2^24 here) and the
    // trunk accepted, then read far outside its input
    detail::ByteWriter w;
    for (std::uint32_t extent : {257u, 4096u, 4096u}) w.u32(extent);
    w.u32(12);
    for (int l = 0; l < 12; ++l) {
        w.u32(1);
        w.u32(0);
        w.u32(0);
    }
    CHECK_THROWS_WITH_AS(decode_conv(w.str(), "crafted.mrl (actor.conv)"),
                         doctest::Contains("crafted.mrl (actor.conv): conv trunk: the grid 257 x "
                                           "4096 x 4096 has 4311744512 values"),
                         CheckpointError);
}

TEST_CASE("conv: an empty batch passes through, what a checkpoint could not keep is refused "
          "when built") {
    // a batch of no samples (a pool used to divide by zero splitting it into blocks)
    const BasicConvStack<double> trunk({2, 5, 5}, {ConvLayer::conv(4, 3), ConvLayer::maxpool2()});
    Rng rng(4);
    const VectorD p = random_parameters(trunk, rng);
    BasicConvWorkspace<double> ws;
    MatrixD out, d_input;
    trunk.forward(p.data(), MatrixD(trunk.input_shape().size(), 0), out, ws);
    CHECK(out.rows() == trunk.output_size());
    CHECK(out.cols() == 0);
    VectorD gradients = VectorD::Constant(p.size(), 7.0);
    trunk.backward(p.data(), gradients.data(), out, MatrixD(trunk.output_size(), 0), ws, true,
                   &d_input);
    CHECK(gradients.cwiseAbs().maxCoeff() == 0.0);  // overwritten with the sum over no samples
    CHECK(d_input.cols() == 0);
    // the limits decode_conv reads a file with hold when a trunk is built, so a trunk that
    // trains can be saved and read back
    CHECK_THROWS_WITH_AS(ConvStack({1, 2, 5000}, {ConvLayer::conv(8, 2)}),
                         doctest::Contains("the grid 1 x 2 x 5000 has an extent above 4096"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(ConvStack({1, 4, 4}, std::vector<ConvLayer>(65, ConvLayer::conv(1, 1))),
                         doctest::Contains("conv trunk: 65 layers, at most 64"),
                         std::invalid_argument);
    CHECK_NOTHROW(ConvStack({1, 4, 4}, std::vector<ConvLayer>(64, ConvLayer::conv(1, 1))));
    // a pool has no planes or kernel (a file keeps it as maxpool2() only)
    const ConvLayer stray{.kind = ConvLayer::Kind::maxpool2, .kernel = 2};
    CHECK_THROWS_WITH_AS(ConvStack({1, 4, 4}, {stray}),
                         doctest::Contains("conv trunk layer 0: maxpool2 with out_channels = 0, "
                                           "kernel = 2: expected 0 and 0"),
                         std::invalid_argument);
    PpoConfig c;
    c.network.conv = {ConvLayer::conv(4, 2), stray};
    CHECK_THROWS_WITH_AS(c.validate(), doctest::Contains("network.conv[1].kernel"),
                         std::invalid_argument);
    // the config refuses the trunk's layer count too, before any network is built
    c.network.conv.assign(65, ConvLayer::conv(1, 1));
    CHECK_THROWS_WITH_AS(
        c.validate(),
        doctest::Contains("network.conv = 65 layers is out of range: expected at most 64"),
        std::invalid_argument);
    c.network.conv.assign(64, ConvLayer::conv(1, 1));
    CHECK_NOTHROW(c.validate());
}

TEST_CASE("conv: forward matches naive loops (conv + ReLU, max pool with odd sizes)") {
    Rng rng(5);
    for (const TrunkCase& c : trunk_cases()) {
        CAPTURE(c.name);
        const BasicConvStack<double> trunk(c.grid, c.layers);
        const VectorD p = random_parameters(trunk, rng);
        const MatrixD x = normal_matrix(c.grid.size(), 3, rng);
        BasicConvWorkspace<double> ws;
        MatrixD out;
        trunk.forward(p.data(), x, out, ws);
        const MatrixD expected = naive_forward(trunk, p, x);
        REQUIRE(out.rows() == expected.rows());
        CHECK((out - expected).cwiseAbs().maxCoeff() < 1e-12);
        CHECK(out.cwiseAbs().maxCoeff() > 0.1);  // not all clipped away by the ReLUs
    }
}

TEST_CASE("conv: backward matches finite differences in double (parameters and input)") {
    Rng rng(9);
    for (const TrunkCase& c : trunk_cases()) {
        CAPTURE(c.name);
        const BasicConvStack<double> trunk(c.grid, c.layers);
        VectorD p = random_parameters(trunk, rng);
        MatrixD x = normal_matrix(c.grid.size(), 3, rng);
        const MatrixD r = normal_matrix(trunk.output_size(), 3, rng);
        BasicConvWorkspace<double> ws;
        MatrixD out, d_input;
        trunk.forward(p.data(), x, out, ws);
        VectorD gradients = VectorD::Constant(p.size(), 7.0);  // overwritten
        trunk.backward(p.data(), gradients.data(), out, r, ws, true, &d_input);
        // central differences; h small enough that no ReLU or pool choice flips in between
        // for these draws (a flip shows as an error of order 1, not 1e-6)
        const double h = 1e-6;
        const auto numeric = [&](double& value) {
            const double saved = value;
            value = saved + h;
            const double up = trunk_loss(trunk, p, x, r);
            value = saved - h;
            const double down = trunk_loss(trunk, p, x, r);
            value = saved;
            return (up - down) / (2 * h);
        };
        for (Eigen::Index i = 0; i < p.size(); ++i) {
            CAPTURE(i);
            CHECK(gradients(i) == doctest::Approx(numeric(p(i))).epsilon(1e-6).scale(1.0));
        }
        for (Eigen::Index i = 0; i < x.size(); ++i) {
            CAPTURE(i);
            CHECK(d_input(i) == doctest::Approx(numeric(x(i))).epsilon(1e-6).scale(1.0));
        }
        CHECK(d_input.cwiseAbs().maxCoeff() > 1e-3);
        // accumulate mode adds the same gradient again
        trunk.forward(p.data(), x, out, ws);
        const VectorD once = gradients;
        trunk.backward(p.data(), gradients.data(), out, r, ws, false);
        CHECK((gradients - 2 * once).cwiseAbs().maxCoeff() < 1e-12);
    }
}

TEST_CASE("conv: a network of a trunk and dense layers matches finite differences") {
    Rng rng(13);
    const BasicConvStack<double> trunk({3, 7, 7}, {ConvLayer::conv(4, 3), ConvLayer::maxpool2(),
                                                   ConvLayer::conv(5, 2)});
    BasicMlp<double> net({trunk.output_size(), 6, 4}, Activation::tanh, trunk);
    net.init_orthogonal(rng, std::sqrt(2.0), 0.5);
    for (Eigen::Index i = 0; i < net.parameters().size(); ++i)
        net.parameters()(i) += 0.05 * rng.normal();  // nonzero biases
    const MatrixD x = normal_matrix(net.input_size(), 5, rng);
    const MatrixD r = normal_matrix(4, 5, rng);
    const auto loss = [&] {
        BasicMlpWorkspace<double> ws;
        return (net.forward(x, ws).array() * r.array()).sum();
    };
    BasicMlpWorkspace<double> ws;
    net.forward(x, ws);
    net.backward(r, ws, GradientMode::overwrite);
    const VectorD analytic = net.gradients();
    CHECK(net.gradient_squared_norm(ws) == doctest::Approx(analytic.squaredNorm()));
    const double h = 1e-6;
    for (Eigen::Index i = 0; i < net.parameters().size(); ++i) {
        CAPTURE(i);
        const double saved = net.parameters()(i);
        net.parameters()(i) = saved + h;
        const double up = loss();
        net.parameters()(i) = saved - h;
        const double down = loss();
        net.parameters()(i) = saved;
        CHECK(analytic(i) == doctest::Approx((up - down) / (2 * h)).epsilon(1e-6).scale(1.0));
    }
    // the trunk's parameters come first and have gradients of their own
    CHECK(analytic.head(trunk.parameter_count()).cwiseAbs().maxCoeff() > 1e-3);
}

TEST_CASE("conv: the same bits with a thread team, in any batch grouping") {
    Rng rng(17);
    const ConvStack trunk({27, 10, 10}, {ConvLayer::conv(16, 3), ConvLayer::conv(32, 3)});
    Mlp net({trunk.output_size(), 64, 9}, Activation::relu, trunk);
    net.init_orthogonal(rng, std::sqrt(2.0f), 0.01f);
    Matrix x(net.input_size(), 96), d(9, 96);
    for (Eigen::Index i = 0; i < x.size(); ++i) x(i) = static_cast<float>(rng.normal());
    for (Eigen::Index i = 0; i < d.size(); ++i) d(i) = static_cast<float>(rng.normal());
    MlpWorkspace alone;
    const Matrix out = net.forward(x, alone);
    net.backward(d, alone, GradientMode::overwrite);
    const Vector gradients = net.gradients();
    const double norm = net.gradient_squared_norm(alone);
    ThreadTeam team(2);
    MlpWorkspace shared;
    shared.team = &team;
    CHECK(net.forward(x, shared) == out);
    net.backward(d, shared, GradientMode::overwrite);
    CHECK(net.gradients() == gradients);
    CHECK(net.gradient_squared_norm(shared) == norm);
}

namespace {

struct NoGrid {
    static constexpr int observation_size = 50;
    static constexpr int action_count = 25;
    void reset(std::uint64_t, std::span<float>) {}
    StepResult step(int, std::span<float>) { return {}; }
};
struct WrongGrid : NoGrid {
    static constexpr GridShape observation_shape{2, 5, 4};
};
struct OtherGrid : NoGrid {
    static constexpr GridShape observation_shape{2, 25, 1};
};
struct RunTimeGrid {
    int observation_size() const { return 12; }
    ActionSpace action_space() const { return ActionSpace::discrete(2); }
    GridShape observation_shape() const { return {3, 2, 2}; }
    void reset(std::uint64_t, std::span<float>) {}
    StepResult step(int, std::span<float>) { return {}; }
};

}  // namespace

TEST_CASE("conv: an environment's grid is checked against its observation and the settings") {
    CHECK(grid_shape_of(testing::MarkerGrid{}) == GridShape{2, 5, 5});
    CHECK(grid_shape_of(RunTimeGrid{}) == GridShape{3, 2, 2});
    CHECK_FALSE(grid_shape_of(NoGrid{}).has_value());
    CHECK_THROWS_WITH_AS(grid_shape_of(WrongGrid{}),
                         doctest::Contains("observation_shape of 2 x 5 x 4 (40 values), but its "
                                           "observation_size is 50"),
                         std::invalid_argument);
    const NetworkConfig conv{.actor_hidden = {32}, .critic_hidden = {32},
                             .conv = {ConvLayer::conv(8, 3)}};
    CHECK_THROWS_WITH_AS(ActorCritic(NoGrid{}, conv),
                         doctest::Contains("NetworkConfig.conv has 1 layer(s) (conv8k3), but the "
                                           "environment declares no grid observation"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(Ppo<NoGrid>(NoGrid{}, {.n_envs = 2, .n_steps = 8, .batch_size = 8,
                                                .network = conv}, 1),
                         doctest::Contains("declares no grid observation"),
                         std::invalid_argument);
    CHECK_THROWS_WITH_AS(
        (PpoConfig{.network = {.conv = {ConvLayer::conv(8, 0)}}}.validate()),
        doctest::Contains("PpoConfig.network.conv[0].kernel = 0 is out of range"),
        std::invalid_argument);
    // a conv policy refuses an environment of another grid, even of the same size
    ActorCritic policy(testing::MarkerGrid{}, conv);
    std::vector<float> obs(50, 0.0f);
    CHECK_THROWS_WITH_AS((void)policy.act_greedy(obs, OtherGrid{}),
                         doctest::Contains("reads grids of 2 x 5 x 5; the environment declares "
                                           "a grid of 2 x 25 x 1"),
                         std::invalid_argument);
}

namespace {

PpoConfig marker_config() {
    return {.n_envs = 8, .n_steps = 32, .batch_size = 64, .n_epochs = 4, .ent_coef = 0.01f,
            .learning_rate = 1e-3f,
            .network = {.actor_hidden = {64}, .critic_hidden = {64},
                        .activation = Activation::relu,
                        .conv = {ConvLayer::conv(16, 3)}}};
}

}  // namespace

TEST_CASE("conv: Ppo trains a conv policy to pick the marked cell, the same bits for a seed "
          "on 1 or 2 learner threads") {
    using testing::MarkerGrid;
    Ppo<MarkerGrid> trainer(MarkerGrid{}, marker_config(), 3);
    REQUIRE(trainer.policy().grid_shape() == GridShape{2, 5, 5});
    const EvaluateOptions eval{.episodes = 200, .seed = 77};
    const double before = evaluate(trainer.policy(), MarkerGrid{}, eval).success_rate();
    for (int i = 0; i < 100; ++i) trainer.iterate();  // 25 600 one-step episodes
    const double after = evaluate(trainer.policy(), MarkerGrid{}, eval).success_rate();
    MESSAGE("greedy success before " << before << ", after " << after);
    // chance under the mask is about 1/13 (the marker and half of the 24 other cells); a
    // policy that reads the marker plane wins every episode. Seeds 1 to 4 reached 0.97 to 1
    // by this iteration (0.84 to 0.94 at 60), so 0.9 leaves room for a compiler's rounding.
    CHECK(before < 0.3);
    CHECK(after > 0.9);
    Ppo<MarkerGrid> again(MarkerGrid{}, marker_config(), 3);
    for (int i = 0; i < 3; ++i) again.iterate();
    PpoConfig threads = marker_config();
    threads.learner_threads = 2;  // a team in the products (its splits: the test above)
    Ppo<MarkerGrid> twice(MarkerGrid{}, threads, 3);
    for (int i = 0; i < 3; ++i) twice.iterate();
    CHECK(again.policy().actor().parameters() == twice.policy().actor().parameters());
    CHECK(again.policy().critic().parameters() == twice.policy().critic().parameters());
}

TEST_CASE("conv: checkpoints store and restore conv policies and refuse another shape") {
    using testing::MarkerGrid;
    Ppo<MarkerGrid> trainer(MarkerGrid{}, marker_config(), 5);
    trainer.iterate();
    CheckpointSections sections;
    store_training(sections, trainer);
    CHECK(sections.count("actor.conv") == 1);
    const CheckpointSections back = decode_checkpoint(encode_checkpoint(sections), "conv.mrl");
    const ActorCritic loaded = load_policy(back, "conv.mrl", MarkerGrid{});
    CHECK(loaded.actor().same_shape(trainer.policy().actor()));
    CHECK(loaded.actor().parameters() == trainer.policy().actor().parameters());
    CHECK(loaded.critic().parameters() == trainer.policy().critic().parameters());
    MarkerGrid env;
    std::vector<float> obs(MarkerGrid::observation_size);
    env.reset(11, obs);
    CHECK(loaded.act_greedy(obs, env) == trainer.policy().act_greedy(obs, env));
    // a trainer of another trunk refuses the file, naming both shapes
    PpoConfig other = marker_config();
    other.network.conv = {ConvLayer::conv(8, 2)};
    Ppo<MarkerGrid> different(MarkerGrid{}, other, 5);
    CHECK_THROWS_WITH_AS(restore_training(back, "conv.mrl", different),
                         doctest::Contains("PpoConfig.network.conv = conv16k3 in the checkpoint, "
                                           "conv8k2 in the trainer"),
                         CheckpointError);
    CheckpointSections policy_only;
    store_policy(policy_only, trainer.policy());
    CHECK_THROWS_WITH_AS(restore_training(policy_only, "conv.mrl", different),
                         doctest::Contains("its actor is conv trunk 2 x 5 x 5 -> conv16k3"),
                         CheckpointError);
    // the same trainer resumes from it
    Ppo<MarkerGrid> resumed(MarkerGrid{}, marker_config(), 99);
    restore_training(back, "conv.mrl", resumed);
    CHECK(resumed.policy().actor().parameters() == trainer.policy().actor().parameters());
    // a damaged trunk section is refused by name
    CheckpointSections broken = back;
    broken["actor.conv"][20] = 9;  // the first layer's planes: 16 -> 9
    CHECK_THROWS_WITH_AS(load_policy(broken, "conv.mrl"),
                         doctest::Contains("conv.mrl (actor): its dense layers take 144 inputs, "
                                           "its conv trunk"),
                         CheckpointError);
}

TEST_CASE("conv: the trunk's settings are saved, read back and checked") {
    PpoConfig c = marker_config();
    c.network.conv = {ConvLayer::conv(16, 3), ConvLayer::maxpool2(), ConvLayer::conv(32, 2)};
    const std::string text = encode_ppo_config(c);
    CHECK(text.find("network.conv conv16k3,maxpool2,conv32k2\n") != std::string::npos);
    CHECK(decode_ppo_config(text, "ppo").network.conv == c.network.conv);
    // written before trunks existed: no line, no trunk
    std::string old = encode_ppo_config(PpoConfig{});
    old.erase(old.find("network.conv"), std::string("network.conv -\n").size());
    CHECK(decode_ppo_config(old, "ppo").network.conv.empty());
    std::string bad = text;
    bad.replace(bad.find("conv32k2"), 8, "conv32x2");
    CHECK_THROWS_WITH_AS(decode_ppo_config(bad, "x.mrl (ppo)"),
                         doctest::Contains("field 'network.conv' has 'conv32x2', expected "
                                           "conv<planes>k<kernel> or maxpool2"),
                         CheckpointError);
    // a GRU behind a trunk is not offered
    CHECK_THROWS_WITH_AS(RecurrentActorCritic(50, ActionSpace::discrete(25), c.network, {}),
                         doctest::Contains("conv trunks are for the feed-forward policy"),
                         std::invalid_argument);
}

TEST_CASE("conv: the C export writes the trunk's layers (tests/export checks what they compute)") {
    ActorCritic policy(testing::MarkerGrid{}, marker_config().network);
    Rng rng(1);
    policy.init(rng);
    const ExportedC c = export_c(policy, {.prefix = "marker"});
    CHECK(c.header.find("2 x 5 x 5 -> conv16k3 -> 16 x 3 x 3") != std::string::npos);
    CHECK(c.source.find("marker_conv(marker_a, 2, 5, 5, 3, marker_b, 16, marker_conv0_w, "
                        "marker_conv0_b);") != std::string::npos);
    CHECK(c.source.find("maxpool2") == std::string::npos);  // no pool, no pool routine
    CHECK(c.parameters == policy.actor().parameters().size());
}
