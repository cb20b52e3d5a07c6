#pragma once
// The small trainer whose checkpoints the fuzzers restore (fuzz_checkpoint, mode 5) and whose
// crafted checkpoints make_corpus writes: 3 observations, 3 actions, episodes of 6 steps.
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include <maskrl/checkpoint.hpp>
#include <maskrl/ppo.hpp>

namespace fuzzing {

struct TinyEnv {
    static constexpr int observation_size = 3;
    static constexpr int action_count = 3;
    int t = 0;
    void reset(std::uint64_t seed, std::span<float> obs) {
        t = 0;
        obs[0] = static_cast<float>(seed % 7) * 0.1f;
        obs[1] = obs[2] = 0.0f;
    }
    maskrl::StepResult step(int a, std::span<float> obs) {
        ++t;
        obs[0] = static_cast<float>(t) * 0.1f;
        obs[1] = static_cast<float>(a);
        obs[2] = 1.0f;
        return {.reward = a == 1 ? 1.0f : 0.0f, .terminated = t == 6};
    }
};

/// Rewrites the last 8 bytes as the checksum of the others (so mutations reach the parsers).
inline void repair_checksum(std::string& bytes) {
    if (bytes.size() < 8) return;
    const std::uint64_t sum =
        maskrl::detail::fnv1a64(std::string_view(bytes).substr(0, bytes.size() - 8));
    for (int i = 0; i < 8; ++i)
        bytes[bytes.size() - 8 + i] = static_cast<char>((sum >> (8 * i)) & 0xff);
}

inline maskrl::PpoConfig tiny_config() {
    maskrl::PpoConfig c;
    c.n_envs = 2;
    c.n_steps = 8;
    c.batch_size = 8;
    c.n_epochs = 1;
    c.network = {{4}, {4}, maskrl::Activation::tanh};
    return c;
}

}  // namespace fuzzing
