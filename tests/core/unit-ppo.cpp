#include <doctest/doctest.h>

#include <cmath>
#include <numeric>

#include "cartpole.hpp"
#include "maskrl/envs/nav/learner.hpp"
#include "maskrl/ppo.hpp"

using namespace maskrl;

TEST_CASE("ppo learns CartPole to a mean return of at least 450") {
    PpoConfig config{.n_envs = 8, .n_steps = 256, .batch_size = 256, .n_epochs = 10,
                     .gamma = 0.99f, .gae_lambda = 0.95f, .ent_coef = 0.0f,
                     .learning_rate = 1e-3f};
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 7);
    double best = 0;
    std::vector<double> recent;
    long long steps = 0;
    while (steps < 400'000) {
        IterationStats s = trainer.iterate();
        steps = s.total_steps;
        for (auto& e : s.episodes) recent.push_back(e.episode_return);
        if (recent.size() > 20) recent.erase(recent.begin(), recent.end() - 20);
        if (recent.size() == 20) {
            const double mean = std::accumulate(recent.begin(), recent.end(), 0.0) / 20;
            best = std::max(best, mean);
            if (mean >= 450) break;
        }
    }
    MESSAGE("CartPole: best mean return over 20 episodes ", best, " after ", steps, " steps");
    CHECK(best >= 450);
}

#include "maskrl/envs/lava_grid.hpp"

TEST_CASE("ppo loss gradients through both networks match finite differences") {
    Rng rng(17);
    const int obs = 6, actions = 4, batch = 8;
    ActorCritic policy(obs, actions, {{9, 7}, {8}, Activation::tanh});
    policy.init(rng);
    for (auto* net : {&policy.actor(), &policy.critic()})
        for (Eigen::Index i = 0; i < net->parameters().size(); ++i)
            net->parameters()(i) += 0.3f * static_cast<float>(rng.normal());
    Matrix x(obs, batch);
    for (Eigen::Index i = 0; i < x.size(); ++i) x(i) = static_cast<float>(rng.normal());
    MaskMatrix mask = MaskMatrix::Constant(actions, batch, true);
    mask(1, 0) = mask(3, 2) = mask(0, 5) = false;
    std::vector<int> taken = {0, 2, 1, 3, 0, 1, 2, 3};
    Vector old_logp(batch), adv(batch), ret(batch), old_v(batch);
    for (int b = 0; b < batch; ++b) {
        old_logp(b) = std::log(0.25f) + 0.4f * static_cast<float>(rng.normal());
        adv(b) = static_cast<float>(rng.normal());
        ret(b) = static_cast<float>(rng.normal());
        old_v(b) = static_cast<float>(rng.normal());
    }
    PpoConfig config;
    config.ent_coef = 0.05f;
    config.clip_range_vf = 0.5f;
    Matrix d_logits(actions, batch), d_values(1, batch);
    Vector scratch(actions);
    auto total = [&](ActorCritic& p) {
        MlpWorkspace wa, wc;
        MaskedCategorical dist;
        dist.compute(p.actor().forward(x, wa), mask);
        const Matrix& v = p.critic().forward(x, wc);
        Matrix dl(actions, batch), dv(1, batch);
        return static_cast<double>(
            ppo_loss(dist, v, taken, old_logp, Matrix(), adv, ret, old_v, config, dl, dv, scratch)
                .total(config));
    };
    MlpWorkspace wa, wc;
    MaskedCategorical dist;
    dist.compute(policy.actor().forward(x, wa), mask);
    const Matrix& v = policy.critic().forward(x, wc);
    const MinibatchLoss loss =
        ppo_loss(dist, v, taken, old_logp, Matrix(), adv, ret, old_v, config, d_logits, d_values,
                 scratch);
    CHECK(loss.clipped > 0);  // the test exercises both sides of the clip
    policy.actor().zero_gradients();
    policy.critic().zero_gradients();
    policy.actor().backward(d_logits, wa);
    policy.critic().backward(d_values, wc);
    const float h = 2e-3f;
    int checked = 0;
    for (auto* net : {&policy.actor(), &policy.critic()}) {
        const Vector analytic = net->gradients();
        for (Eigen::Index i = 0; i < net->parameters().size(); i += 5) {
            const float saved = net->parameters()(i);
            net->parameters()(i) = saved + h;
            const double up = total(policy);
            net->parameters()(i) = saved - h;
            const double down = total(policy);
            net->parameters()(i) = saved;
            CHECK(analytic(i) == doctest::Approx((up - down) / (2 * h)).epsilon(3e-2).scale(0.5));
            ++checked;
        }
    }
    CHECK(checked > 30);
}

TEST_CASE("ppo loss: per-component ratios clip each choice on its own") {
    // one sample of two components of two choices at even odds; the old policy gave the first
    // choice e^0.5 times and the second e^-0.05 times today's probability
    const std::vector<int> nvec = {2, 2}, taken = {0, 1};
    MaskedCategorical dist;
    const Matrix zero = Matrix::Zero(4, 1);
    const MaskMatrix open = MaskMatrix::Constant(4, 1, true);
    dist.compute(zero, open, nvec);
    Matrix old_components(2, 1);
    old_components << std::log(0.5f) + 0.5f, std::log(0.5f) - 0.05f;
    Vector old_joint(1), adv(1), ret(1), old_v(1);
    old_joint << old_components.sum();
    adv << 1.0f;
    ret << 0.0f;
    old_v << 0.0f;
    const Matrix v = Matrix::Zero(1, 1);
    Matrix dl(4, 1), dv(1, 1);
    Vector scratch(4);
    PpoConfig config;  // clip 0.2
    const MinibatchLoss joint =
        ppo_loss(dist, v, taken, old_joint, old_components, adv, ret, old_v, config, dl, dv,
                 scratch);
    // joint ratio e^-0.45 = 0.638, below 0.8: the min keeps it
    CHECK(joint.policy_loss == doctest::Approx(-std::exp(-0.45)));
    CHECK(joint.clipped == 1);
    config.per_component_ratio = true;
    const MinibatchLoss parts =
        ppo_loss(dist, v, taken, old_joint, old_components, adv, ret, old_v, config, dl, dv,
                 scratch);
    // ratios e^-0.5 = 0.607 (the min keeps it) and e^0.05 = 1.051 (inside), averaged
    CHECK(parts.policy_loss == doctest::Approx(-(std::exp(-0.5) + std::exp(0.05)) / 2));
    CHECK(parts.clipped == 1);
    CHECK(parts.approx_kl == doctest::Approx(joint.approx_kl));
    // d/dz: component c's rows get -A ratio_c / 2 ([j = taken] - 1/2); entropy 0.01 adds
    // nothing at even odds (its gradient is 0 at the uniform distribution)
    const double w0 = -std::exp(-0.5) / 2, w1 = -std::exp(0.05) / 2;
    CHECK(dl(0, 0) == doctest::Approx(w0 * 0.5));
    CHECK(dl(1, 0) == doctest::Approx(-w0 * 0.5));
    CHECK(dl(2, 0) == doctest::Approx(-w1 * 0.5));
    CHECK(dl(3, 0) == doctest::Approx(w1 * 0.5));
    // too few rows of old log-probabilities are refused, not read past
    CHECK_THROWS_WITH_AS(ppo_loss(dist, v, taken, old_joint, Matrix(1, 1), adv, ret, old_v,
                                  config, dl, dv, scratch),
                         doctest::Contains("per_component_ratio needs 2 x 1"),
                         std::invalid_argument);
}

TEST_CASE("ppo loss: per-component gradients at the logits match finite differences") {
    Rng rng(23);
    const std::vector<int> nvec = {3, 2, 4};
    const int actions = 9, batch = 10, k = 3;
    Matrix z(actions, batch);
    for (Eigen::Index i = 0; i < z.size(); ++i) z(i) = static_cast<float>(rng.normal());
    MaskMatrix mask = MaskMatrix::Constant(actions, batch, true);
    mask(1, 0) = mask(6, 3) = mask(8, 7) = false;
    std::vector<int> taken(static_cast<std::size_t>(batch * k));
    for (int b = 0; b < batch; ++b) {
        taken[b * k] = 2 * (b % 2);
        taken[b * k + 1] = b % 2;
        taken[b * k + 2] = (b * 3) % 4;
    }
    taken[3 * k + 2] = 0;  // sample 3's choice 1 of component 2 (row 6) is masked
    MaskedCategorical dist;
    dist.compute(z, mask, nvec);
    Matrix old_components(k, batch);
    Vector old_joint(batch), adv(batch), ret(batch), old_v(batch);
    for (int b = 0; b < batch; ++b) {
        float sum = 0;
        for (int c = 0; c < k; ++c) {
            old_components(c, b) = dist.log_probs()(dist.offset(c) + taken[b * k + c], b) +
                                   0.3f * static_cast<float>(rng.normal());
            sum += old_components(c, b);
        }
        old_joint(b) = sum;
        adv(b) = static_cast<float>(rng.normal());
        ret(b) = old_v(b) = 0.0f;
    }
    PpoConfig config;
    config.ent_coef = 0.05f;
    config.per_component_ratio = true;
    const Matrix v = Matrix::Zero(1, batch);
    Matrix d_logits(actions, batch), dl(actions, batch), dv(1, batch);
    Vector scratch(actions);
    const MinibatchLoss loss = ppo_loss(dist, v, taken, old_joint, old_components, adv, ret,
                                        old_v, config, d_logits, dv, scratch);
    CHECK(loss.clipped > 0);  // both sides of the clip
    CHECK(loss.clipped < batch);
    const auto total = [&](const Matrix& logits) {
        MaskedCategorical d;
        d.compute(logits, mask, nvec);
        return static_cast<double>(ppo_loss(d, v, taken, old_joint, old_components, adv, ret,
                                            old_v, config, dl, dv, scratch)
                                       .total(config));
    };
    const float h = 1e-3f;
    for (int b = 0; b < batch; ++b)
        for (int a = 0; a < actions; ++a) {
            Matrix up = z, down = z;
            up(a, b) += h;
            down(a, b) -= h;
            const double numeric = (total(up) - total(down)) / (2 * h);
            CHECK(d_logits(a, b) == doctest::Approx(numeric).epsilon(2e-2).scale(0.05));
        }
}

TEST_CASE("ppo: per-component ratios change nothing for one component") {
    auto train = [](bool per_component) {
        PpoConfig config{.n_envs = 2, .n_steps = 128, .batch_size = 64, .n_epochs = 3};
        config.per_component_ratio = per_component;
        Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 5);
        for (int i = 0; i < 3; ++i) trainer.iterate();
        return Vector(trainer.policy().actor().parameters());
    };
    CHECK(train(true) == train(false));  // Discrete: the same bits
}

TEST_CASE("ppo: same seed, same build, bit-identical parameters") {
    auto train = [](std::uint64_t seed) {
        PpoConfig config{.n_envs = 2, .n_steps = 128, .batch_size = 64, .n_epochs = 3,
                         .env_threads = 2};
        Ppo<testing::CartPole> trainer(testing::CartPole{}, config, seed);
        for (int i = 0; i < 4; ++i) trainer.iterate();
        return std::pair(Vector(trainer.policy().actor().parameters()),
                         Vector(trainer.policy().critic().parameters()));
    };
    const auto a = train(5), b = train(5), c = train(6);
    CHECK(a.first == b.first);
    CHECK(a.second == b.second);
    CHECK(a.first != c.first);
}

TEST_CASE("ppo: masking decides LavaGrid, and the masked agent learns far faster") {
    // Steps until the success rate over the last 50 episodes reaches 90 %.
    auto steps_to_solve = [](bool masked) {
        PpoConfig config{.n_envs = 8, .n_steps = 64, .batch_size = 128, .n_epochs = 4,
                         .gamma = 0.98f, .ent_coef = 0.01f, .learning_rate = 1e-3f};
        Ppo<envs::LavaGrid> trainer(envs::LavaGrid(masked), config, 21);
        std::vector<char> recent;
        while (trainer.total_steps() < 150'000) {
            for (const auto& e : trainer.iterate().episodes) recent.push_back(e.success);
            if (recent.size() >= 50) {
                const long ok = std::count(recent.end() - 50, recent.end(), 1);
                if (ok >= 45) return trainer.total_steps();
            }
        }
        return trainer.total_steps();
    };
    const long long masked = steps_to_solve(true), unmasked = steps_to_solve(false);
    MESSAGE("LavaGrid steps to 90 % success: masked ", masked, ", unmasked ", unmasked);
    CHECK(masked < 150'000);
    CHECK(masked * 3 <= unmasked);
}

TEST_CASE("ppo config: out-of-range values are refused by name") {
    auto rejects = [](PpoConfig c, const char* field) {
        try {
            c.validate();
            return false;
        } catch (const std::invalid_argument& e) {
            return std::string(e.what()).find(field) != std::string::npos;
        }
    };
    CHECK(rejects({.n_envs = 0}, "n_envs"));
    CHECK(rejects({.n_steps = 16, .batch_size = 64}, "batch_size"));
    CHECK(rejects({.gamma = 1.5f}, "gamma"));
    CHECK(rejects({.clip_range = -0.1f}, "clip_range"));
    CHECK(rejects({.learning_rate = 0.0f}, "learning_rate"));
    CHECK(rejects({.lr_schedule = LrSchedule::linear}, "lr_horizon"));
    CHECK(rejects({.max_grad_norm = std::numeric_limits<float>::infinity()}, "max_grad_norm"));
    CHECK_NOTHROW(maskrl::envs::nav::paper_learner(1000).validate());
}

TEST_CASE("ppo: the linear schedule decays to zero at the horizon") {
    PpoConfig config{.n_envs = 1, .n_steps = 100, .batch_size = 50, .n_epochs = 1,
                     .learning_rate = 1e-3f, .lr_schedule = LrSchedule::linear,
                     .lr_horizon = 400};
    Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 1);
    CHECK(trainer.iterate().learning_rate == doctest::Approx(1e-3 * 0.75));
    CHECK(trainer.iterate().learning_rate == doctest::Approx(1e-3 * 0.5));
    trainer.iterate();
    CHECK(trainer.iterate().learning_rate == doctest::Approx(0.0));
}

TEST_CASE("ppo: learner_threads changes no bit of the trained parameters") {
    auto train = [](int threads) {
        PpoConfig config{.n_envs = 2, .n_steps = 128, .batch_size = 64, .n_epochs = 2};
        config.network = {{256, 128}, {512, 256}, Activation::relu};  // big enough to split
        config.learner_threads = threads;
        Ppo<testing::CartPole> trainer(testing::CartPole{}, config, 21);
        for (int i = 0; i < 3; ++i) trainer.iterate();
        return std::pair(Vector(trainer.policy().actor().parameters()),
                         Vector(trainer.policy().critic().parameters()));
    };
    const auto one = train(1), two = train(2), three = train(3);
    CHECK(one.first == two.first);
    CHECK(one.second == two.second);
    CHECK(one.first == three.first);
    CHECK(one.second == three.second);
}
