// libFuzzer target: the checkpoint reader. The first byte picks what the rest feeds:
// 0: the whole file format, with the checksum repaired so that mutations reach the section
//    parsers; 1: the raw file format; 2..4: one section parser (network, Adam, generators).
// Every input must end in a CheckpointError or a valid result, never a crash or a leak.
#include <cstddef>
#include <cstdint>
#include <string>

#include <maskrl/checkpoint.hpp>
#include <maskrl/errors.hpp>
#include <maskrl/training_state.hpp>

#include "tiny_trainer.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0) return 0;
    const int mode = data[0] % 6;
    std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
    try {
        switch (mode) {
            case 5: {
                static maskrl::Ppo<fuzzing::TinyEnv> trainer(fuzzing::TinyEnv{},
                                                             fuzzing::tiny_config(), 1);
                fuzzing::repair_checksum(bytes);
                const auto sections = maskrl::decode_checkpoint(bytes, "fuzz");
                maskrl::restore_training(sections, "fuzz", trainer);
                (void)trainer.iterate();
                break;
            }
            case 0:
            case 1: {
                if (mode == 0) fuzzing::repair_checksum(bytes);
                const auto sections = maskrl::decode_checkpoint(bytes, "fuzz");
                const maskrl::ActorCritic policy = maskrl::load_policy(sections, "fuzz", 0, 0);
                if (sections.count("adam.actor"))
                    maskrl::decode_adam(sections.at("adam.actor"),
                                        policy.actor().parameters().size(), "fuzz");
                if (sections.count("rng")) maskrl::decode_rngs(sections.at("rng"), "fuzz");
                break;
            }
            case 2: maskrl::decode_mlp(bytes, "fuzz"); break;
            case 3: maskrl::decode_adam(bytes, 64, "fuzz"); break;
            default: maskrl::decode_rngs(bytes, "fuzz"); break;
        }
    } catch (const maskrl::FileError&) {
    } catch (const maskrl::NonFiniteError&) {  // mode 5: accepted weights so large that
    }                                          // training overflows, refused by name
    return 0;
}
