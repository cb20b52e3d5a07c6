// libFuzzer target: an agent file as eval, render, search and export load it
// (nav_example::agent_of_sections: the networks, the whole action space against NavEnv's, the
// metadata), with the checksum repaired so that mutations reach the section parsers, and then
// actions taken with whatever is accepted. A crafted space that the loader let through would
// write past the action buffer here, which AddressSanitizer reports. Every input must end in a
// one-line error or in actions, one per episode, each an allowed action.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <maskrl/errors.hpp>

#include "../examples/nav/agent.hpp"
#include "tiny_trainer.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using maskrl::envs::nav::NavEnv;
    std::string bytes(reinterpret_cast<const char*>(data), size);
    fuzzing::repair_checksum(bytes);
    try {
        const auto sections = maskrl::decode_checkpoint(bytes, "fuzz.mrl");
        const nav_example::LoadedAgent agent = nav_example::agent_of_sections(sections, "fuzz.mrl");
        constexpr int episodes = 3;
        maskrl::Matrix obs(NavEnv::observation_size, episodes);
        for (Eigen::Index i = 0; i < obs.size(); ++i)
            obs.data()[i] = static_cast<float>(i % 7) / 7.0f;
        maskrl::MaskMatrix masks(NavEnv::action_count, episodes);
        masks.setConstant(true);
        masks(0, 1) = false;  // some masked choices, so a wrong mask layout shows
        masks(4, 2) = false;
        std::vector<maskrl::Rng> rngs;
        for (int b = 0; b < episodes; ++b) rngs.emplace_back(static_cast<std::uint64_t>(b + 1));
        std::array<maskrl::Rng*, episodes> rng_of{&rngs[0], &rngs[1], &rngs[2]};
        std::array<int, episodes> actions{};
        const std::array<int, episodes> slots{0, 1, 2};
        nav_example::NavPolicy::Memory memory = agent.policy.memory(episodes);
        nav_example::NavPolicy::Workspace ws;
        for (const bool deterministic : {false, true}) {
            agent.policy.act(obs, masks, rng_of, deterministic, actions, slots, memory, ws);
            for (int b = 0; b < episodes; ++b)
                if (actions[b] < 0 || actions[b] >= NavEnv::action_count || !masks(actions[b], b))
                    __builtin_trap();  // an accepted agent chose an action it may not take
        }
        (void)agent.policy.values(obs, slots, memory, ws);
    } catch (const maskrl::FileError&) {
    } catch (const nav_example::UsageError&) {
    } catch (const maskrl::NonFiniteError&) {  // accepted weights so large that the logits
    }                                          // overflow: refused by name
    return 0;
}
