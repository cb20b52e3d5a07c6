#pragma once
/// \file
/// Saving and restoring a Ppo trainer's whole state (networks, optimiser, generators,
/// counters) for resuming training.

#include <string>

#include "maskrl/checkpoint.hpp"
#include "maskrl/ppo.hpp"

namespace maskrl {

/// Adds the trainer's policy, optimiser state, generators and counters to `sections`.
template <Environment E>
void store_training(CheckpointSections& sections, Ppo<E>& trainer) {
    store_policy(sections, trainer.policy());
    sections["adam.actor"] = encode_adam(trainer.actor_optimizer());
    sections["adam.critic"] = encode_adam(trainer.critic_optimizer());
    std::vector<Rng::State> rngs{trainer.rng().state()};
    for (auto& r : trainer.envs().episode_rngs()) rngs.push_back(r.state());
    sections["rng"] = encode_rngs(rngs);
    detail::ByteWriter w;
    w.u64(static_cast<std::uint64_t>(trainer.total_steps()));
    w.u64(static_cast<std::uint64_t>(trainer.iterations()));
    sections["progress"] = std::move(w.str());
}

/// Restores what store_training saved into a trainer built with the same configuration.
/// Throws CheckpointError if a section is missing or its shapes differ from the trainer's.
template <Environment E>
void restore_training(const CheckpointSections& sections, const std::string& origin,
                      Ppo<E>& trainer) {
    ActorCritic policy = load_policy(sections, origin, E::observation_size, E::action_count);
    if (!policy.actor().same_shape(trainer.policy().actor()) ||
        !policy.critic().same_shape(trainer.policy().critic()))
        throw CheckpointError(origin + ": its network shapes differ from the configured ones");
    const auto rngs = decode_rngs(require_section(sections, "rng", origin), origin + " (rng)");
    auto& env_rngs = trainer.envs().episode_rngs();
    if (rngs.size() != env_rngs.size() + 1)
        throw CheckpointError(origin + ": saved with " + std::to_string(rngs.size() - 1) +
                              " environments, the trainer has " + std::to_string(env_rngs.size()));
    trainer.actor_optimizer() =
        decode_adam(require_section(sections, "adam.actor", origin),
                    policy.actor().parameters().size(), origin + " (adam.actor)");
    trainer.critic_optimizer() =
        decode_adam(require_section(sections, "adam.critic", origin),
                    policy.critic().parameters().size(), origin + " (adam.critic)");
    detail::ByteReader progress(require_section(sections, "progress", origin),
                                origin + " (progress)");
    const auto total_steps = static_cast<long long>(progress.u64());
    const auto iterations = static_cast<long long>(progress.u64());
    trainer.policy().actor().parameters() = policy.actor().parameters();
    trainer.policy().critic().parameters() = policy.critic().parameters();
    trainer.rng().set_state(rngs[0]);
    for (std::size_t i = 0; i < env_rngs.size(); ++i) env_rngs[i].set_state(rngs[i + 1]);
    trainer.set_progress(total_steps, iterations);
}

}  // namespace maskrl
