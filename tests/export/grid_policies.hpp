#pragma once
// The conv policies of the C export's tests: the harvest study's networks on its 10x10 and 24x24
// maps (conv16k3-conv32k3 and conv16k3-maxpool2-conv32k2-maxpool2, then dense 128 ReLU), with
// fixed random weights and observation statistics taken from random play. maskrl-export-grid
// (grid_gen.cpp) exports them at build time; unit-export-c.cpp rebuilds the same ones here and
// compares the C files with the library. Beside them, three small policies for the other paths
// of the export: a trunk that ends in a pool of an odd grid, a single dense layer, and a GRU
// actor, each with observation statistics. No training: what is checked is that the C forward
// pass computes the library's, which random weights exercise as well as trained ones.
#include <algorithm>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <maskrl/envs/harvest.hpp>
#include <maskrl/observation_normalizer.hpp>
#include <maskrl/policy.hpp>
#include <maskrl/random.hpp>
#include <maskrl/recurrent_policy.hpp>

namespace grid_export {

/// A policy and the statistics it normalises its observations with.
struct GridPolicy {
    maskrl::ActorCritic policy;
    maskrl::ObservationNormalizer normalizer;
};

/// The study's network for `map` (10 or 24), weights drawn with a seed of its own; the policy
/// head's gain is 1, not the library's 0.01, so that the logits differ by more than rounding
/// and the argmax is a real comparison.
inline maskrl::NetworkConfig network(int map) {
    maskrl::NetworkConfig net{{128}, {128}, maskrl::Activation::relu};
    net.conv = map == 24 ? std::vector<maskrl::ConvLayer>{maskrl::ConvLayer::conv(16, 3),
                                                          maskrl::ConvLayer::maxpool2(),
                                                          maskrl::ConvLayer::conv(32, 2),
                                                          maskrl::ConvLayer::maxpool2()}
                         : std::vector<maskrl::ConvLayer>{maskrl::ConvLayer::conv(16, 3),
                                                          maskrl::ConvLayer::conv(32, 3)};
    net.policy_head_gain = 1.0;
    return net;
}

/// The mask of `env`'s state: all open, then the study's restrictions.
inline void mask_of(const maskrl::envs::Harvest& env, std::vector<unsigned char>& mask) {
    const auto n = static_cast<std::size_t>(env.action_space().size());
    const auto allowed = std::make_unique<bool[]>(n);
    std::fill_n(allowed.get(), n, true);
    env.action_mask({allowed.get(), n});
    mask.assign(allowed.get(), allowed.get() + n);
}

/// States of `episodes` random-play episodes on `map` (uniform over the allowed choices of
/// each component), each observation with its mask.
struct States {
    std::vector<std::vector<float>> observations;
    std::vector<std::vector<unsigned char>> masks;
};

inline States random_play(int map, int episodes, std::uint64_t seed) {
    maskrl::envs::Harvest env({.map_size = map});
    const maskrl::ActionSpace space = env.action_space();
    maskrl::Rng rng(seed);
    States out;
    std::vector<float> obs(static_cast<std::size_t>(env.observation_size()));
    std::vector<unsigned char> mask;
    std::vector<int> action(space.nvec.size());
    for (int e = 0; e < episodes; ++e) {
        env.reset(0, obs);
        for (bool done = false; !done;) {
            mask_of(env, mask);
            out.observations.push_back(obs);
            out.masks.push_back(mask);
            int first = 0;
            for (std::size_t c = 0; c < space.nvec.size(); ++c) {
                const int n = space.nvec[c];
                std::vector<int> allowed;
                for (int a = 0; a < n; ++a)
                    if (mask[static_cast<std::size_t>(first + a)]) allowed.push_back(a);
                action[c] = allowed[rng.below(allowed.size())];
                first += n;
            }
            const auto r = env.step(action, obs);
            done = r.terminated || r.truncated;
        }
    }
    return out;
}

/// The policy for `map` (10 or 24) and its statistics from 5 random-play episodes.
inline GridPolicy make(int map) {
    maskrl::envs::Harvest env({.map_size = map});
    GridPolicy g{maskrl::ActorCritic(env, network(map)),
                 maskrl::ObservationNormalizer(env.observation_size(), 10.0f)};
    maskrl::Rng rng(20261224 + static_cast<std::uint64_t>(map));
    g.policy.init(rng);
    const States states = random_play(map, 5, 7 + static_cast<std::uint64_t>(map));
    maskrl::Matrix batch(env.observation_size(), static_cast<Eigen::Index>(states.observations.size()));
    for (std::size_t j = 0; j < states.observations.size(); ++j)
        for (int i = 0; i < env.observation_size(); ++i)
            batch(i, static_cast<Eigen::Index>(j)) = states.observations[j][static_cast<std::size_t>(i)];
    g.normalizer.update(batch);
    return g;
}

/// Statistics of `n`-value observations, clipped at 3, from 64 draws whose means and spreads
/// differ per value.
inline maskrl::ObservationNormalizer random_statistics(int n, std::uint64_t seed) {
    maskrl::ObservationNormalizer statistics(n, 3.0f);
    maskrl::Rng rng(seed);
    maskrl::Matrix batch(n, 64);
    for (Eigen::Index j = 0; j < batch.cols(); ++j)
        for (int i = 0; i < n; ++i)
            batch(i, j) = static_cast<float>(0.5 * (i % 7) - 1.0 + (0.5 + 0.1 * (i % 5)) * rng.normal());
    statistics.update(batch);
    return statistics;
}

/// `count` observations of `n` values spread four times as widely as random_statistics' draws,
/// so that many normalised values pass the clip.
inline std::vector<std::vector<float>> random_observations(int n, int count, std::uint64_t seed) {
    maskrl::Rng rng(seed);
    std::vector<std::vector<float>> out(static_cast<std::size_t>(count),
                                        std::vector<float>(static_cast<std::size_t>(n)));
    for (auto& obs : out)
        for (int i = 0; i < n; ++i)
            obs[static_cast<std::size_t>(i)] =
                static_cast<float>(0.5 * (i % 7) - 1.0 + 4.0 * (0.5 + 0.1 * (i % 5)) * rng.normal());
    return out;
}

/// A trunk that ends in a pool of an odd grid: 3 x 7 x 7 -> conv4k2 -> conv4k2 -> maxpool2
/// (5 x 5 -> 2 x 2: the last row and column dropped), dense 8 tanh, MultiDiscrete([3, 4]).
inline GridPolicy make_odd_pool() {
    maskrl::NetworkConfig net{{8}, {8}, maskrl::Activation::tanh};
    net.conv = {maskrl::ConvLayer::conv(4, 2), maskrl::ConvLayer::conv(4, 2),
                maskrl::ConvLayer::maxpool2()};
    net.policy_head_gain = 1.0;
    GridPolicy g{maskrl::ActorCritic(3 * 7 * 7, maskrl::ActionSpace::multi_discrete({3, 4}), net,
                                     maskrl::GridShape{3, 7, 7}),
                 random_statistics(3 * 7 * 7, 31)};
    maskrl::Rng rng(32);
    g.policy.init(rng);
    return g;
}

/// A single dense layer (no hidden one): 5 inputs, 4 actions.
inline GridPolicy make_single_layer() {
    maskrl::NetworkConfig net{{}, {8}, maskrl::Activation::relu};
    net.policy_head_gain = 1.0;
    GridPolicy g{maskrl::ActorCritic(5, maskrl::ActionSpace::discrete(4), net),
                 random_statistics(5, 41)};
    maskrl::Rng rng(42);
    g.policy.init(rng);
    return g;
}

/// Two dense layers (6 ReLU units, then 4 actions) on 5 raw inputs, no statistics: exported in
/// int8, a large enough input overflows a hidden unit to infinity before the second layer
/// quantises it.
inline maskrl::ActorCritic make_relu_pair() {
    maskrl::NetworkConfig net{{6}, {8}, maskrl::Activation::relu};
    net.policy_head_gain = 1.0;
    maskrl::ActorCritic policy(5, maskrl::ActionSpace::discrete(4), net);
    maskrl::Rng rng(43);
    policy.init(rng);
    return policy;
}

/// A GRU actor (8 units, then dense 8 tanh) on 6 inputs, 3 actions, with statistics.
struct RecurrentPolicy {
    maskrl::RecurrentActorCritic policy;
    maskrl::ObservationNormalizer normalizer;
};

inline RecurrentPolicy make_recurrent() {
    maskrl::NetworkConfig net{{8}, {8}, maskrl::Activation::tanh};
    net.policy_head_gain = 1.0;
    RecurrentPolicy r{maskrl::RecurrentActorCritic(6, maskrl::ActionSpace::discrete(3), net,
                                                   {.hidden = 8}),
                      random_statistics(6, 51)};
    maskrl::Rng rng(52);
    r.policy.init(rng);
    return r;
}

}  // namespace grid_export
