// Writes the crafted checkpoints of the fuzz corpus (fuzz/corpus/checkpoint/train-*): a valid
// training state of the small trainer and one file per attack that a checksum does not stop,
// each with the checksum fixed up and mode byte 5 (restore into the trainer) in front.
// With a second folder it also writes the agents of fuzz-agent's corpus there (agent-*): an MLP
// and a GRU agent as training writes them, and each with a crafted `space` section whose
// components add up to NavEnv's 5 actions (MultiDiscrete [2, 3], [1, 4], [5], [1, 1, 1, 1, 1])
// or do not (MultiBinary(3), Discrete(4)), all with valid checksums and no mode byte.
// Usage: make-corpus DIR [AGENT_DIR]
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/training_state.hpp>

#include "tiny_trainer.hpp"

namespace {

void write(const std::string& dir, const std::string& name,
           const maskrl::CheckpointSections& sections) {
    std::ofstream out(dir + "/" + name, std::ios::binary);
    out << '\x05' << maskrl::encode_checkpoint(sections);
    if (!out) std::fprintf(stderr, "cannot write %s/%s\n", dir.c_str(), name.c_str());
}

std::string progress(std::uint64_t steps, std::uint64_t iterations, bool trailing = false) {
    maskrl::detail::ByteWriter w;
    w.u64(steps);
    w.u64(iterations);
    std::string s = std::move(w.str());
    if (trailing) s += '\0';
    return s;
}

/// The agents of fuzz-agent's corpus, into `dir`.
void write_agents(const std::string& dir) {
    using maskrl::ActionSpace;
    using maskrl::envs::nav::NavEnv;
    const maskrl::NetworkConfig net{{8}, {8}, maskrl::Activation::tanh};
    const auto nav_space = ActionSpace::discrete(NavEnv::action_count);
    const std::vector<std::pair<std::string, ActionSpace>> crafted{
        {"md-2-3", ActionSpace::multi_discrete({2, 3})},
        {"md-1-4", ActionSpace::multi_discrete({1, 4})},
        {"md-5", ActionSpace::multi_discrete({5})},
        {"md-1x5", ActionSpace::multi_discrete({1, 1, 1, 1, 1})},
        {"mb-3", ActionSpace::multi_binary(3)},
        {"d-4", ActionSpace::discrete(4)}};
    for (const bool recurrent : {false, true}) {
        maskrl::CheckpointSections agent;
        if (recurrent)
            maskrl::store_policy(agent, maskrl::RecurrentActorCritic(NavEnv::observation_size,
                                                                     nav_space, net,
                                                                     {.hidden = 4}));
        else
            maskrl::store_policy(agent,
                                 maskrl::ActorCritic(NavEnv::observation_size, nav_space, net));
        agent["meta"] = R"({"format": "maskrl-nav agent", "mask": "advanced"})";
        const std::string kind = recurrent ? "gru" : "mlp";
        const auto put = [&](const std::string& name, const maskrl::CheckpointSections& s) {
            std::ofstream out(dir + "/agent-" + kind + "-" + name, std::ios::binary);
            out << maskrl::encode_checkpoint(s);
            if (!out) std::fprintf(stderr, "cannot write %s/agent-%s-%s\n", dir.c_str(),
                                   kind.c_str(), name.c_str());
        };
        put("valid", agent);
        for (const auto& [name, space] : crafted) {
            auto s = agent;
            s["space"] = maskrl::encode_spaces({NavEnv::observation_size, space});
            put(name, s);
        }
    }
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2 && argc != 3) {
        std::fprintf(stderr, "usage: %s DIR [AGENT_DIR]\n", argv[0]);
        return 2;
    }
    if (argc == 3) write_agents(argv[2]);
    const std::string dir = argv[1];
    maskrl::Ppo<fuzzing::TinyEnv> trainer(fuzzing::TinyEnv{}, fuzzing::tiny_config(), 7);
    trainer.iterate();
    trainer.iterate();
    maskrl::CheckpointSections valid;
    maskrl::store_training(valid, trainer);
    write(dir, "train-valid", valid);

    auto rngs = [&] {
        std::vector<maskrl::Rng::State> states{trainer.rng().state()};
        for (auto& r : trainer.envs().episode_rngs()) states.push_back(r.state());
        return states;
    };
    {  // an all-zero generator: Rng::below would loop for ever in the shuffle
        auto s = valid;
        auto states = rngs();
        states[0].words = {};
        s["rng"] = maskrl::encode_rngs(states);
        write(dir, "train-zero-rng", s);
    }
    {  // no generator states at all
        auto s = valid;
        s["rng"] = maskrl::encode_rngs({});
        write(dir, "train-empty-rng", s);
    }
    {  // a step count far past any run (every stage would count as done)
        auto s = valid;
        const std::uint64_t steps = std::uint64_t{1} << 62;
        s["progress"] = progress(steps, steps / 16);
        write(dir, "train-huge-steps", s);
    }
    {  // a step count near 2^64 (the linear schedule's rate would explode)
        auto s = valid;
        s["progress"] = progress(~std::uint64_t{0} - 15, (~std::uint64_t{0} - 15) / 16);
        write(dir, "train-wrapped-steps", s);
    }
    {  // counters that do not match (steps not a whole number of iterations)
        auto s = valid;
        s["progress"] = progress(33, 2);
        write(dir, "train-odd-steps", s);
    }
    {  // one byte after the counters
        auto s = valid;
        s["progress"] = progress(32, 2, true);
        write(dir, "train-progress-trailing", s);
    }
    {  // Adam moments: NaN first moment, negative and infinite second moments, 2^64-1 steps
        auto s = valid;
        maskrl::AdamState a = trainer.actor_optimizer();
        a.first_moment(0) = std::numeric_limits<float>::quiet_NaN();
        s["adam.actor"] = maskrl::encode_adam(a);
        write(dir, "train-adam-nan", s);
        a = trainer.actor_optimizer();
        a.second_moment(1) = -1.0f;
        s["adam.actor"] = maskrl::encode_adam(a);
        write(dir, "train-adam-negative", s);
        a = trainer.critic_optimizer();
        a.second_moment(0) = std::numeric_limits<float>::infinity();
        s["adam.actor"] = valid["adam.actor"];
        s["adam.critic"] = maskrl::encode_adam(a);
        write(dir, "train-adam-inf", s);
        a = trainer.actor_optimizer();
        a.steps = -1;  // written as 2^64 - 1
        s["adam.critic"] = valid["adam.critic"];
        s["adam.actor"] = maskrl::encode_adam(a);
        write(dir, "train-adam-steps", s);
    }
    {  // a spare normal flag other than 0 or 1
        auto s = valid;
        auto states = rngs();
        states[1].has_spare = 2;
        s["rng"] = maskrl::encode_rngs(states);
        write(dir, "train-rng-spare", s);
    }
    {  // sections missing
        for (const char* name : {"progress", "rng", "adam.critic", "ppo"}) {
            auto s = valid;
            s.erase(name);
            write(dir, std::string("train-without-") + name, s);
        }
    }
    std::printf("wrote the crafted checkpoints into %s\n", dir.c_str());
    return 0;
}
