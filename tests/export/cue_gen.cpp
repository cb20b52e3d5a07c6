// Trains a recurrent policy (a GRU actor) on the cue corridor, the memory task, and exports it:
// OUT/cue_gru.mrl (the policy), OUT/cue_gru.{h,c} (float32) and OUT/cue_gru_q8.{h,c} (int8).
// The build runs it so that tests/export/unit-export-c.cpp can check the exported memory.
//
//     maskrl-export-cue OUT
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include <maskrl/checkpoint.hpp>
#include <maskrl/envs/cue_corridor.hpp>
#include <maskrl/export_c.hpp>
#include <maskrl/recurrent_ppo.hpp>

int main(int argc, char** argv) try {
    if (argc != 2) {
        std::fprintf(stderr, "usage: maskrl-export-cue OUT\n");
        return 2;
    }
    using namespace maskrl;
    const std::filesystem::path out(argv[1]);
    std::filesystem::create_directories(out);
    PpoConfig config;
    config.n_envs = 8;
    config.n_steps = 72;
    config.batch_size = 144;
    config.n_epochs = 4;
    config.learning_rate = 1e-3f;
    config.network = {{32}, {32}, Activation::tanh};
    RecurrentPpo<envs::CueCorridor> trainer(envs::CueCorridor(8), config, {.hidden = 32}, 1);
    for (int i = 0; i < 40; ++i) trainer.iterate();
    CheckpointSections sections;
    store_policy(sections, trainer.policy());
    write_checkpoint_file(out / "cue_gru.mrl", sections);
    for (const auto& [prefix, weights] :
         {std::pair{std::string("cue_gru"), CWeights::float32},
          std::pair{std::string("cue_gru_q8"), CWeights::int8}}) {
        const ExportedC c = export_c(trainer.policy(), {.prefix = prefix, .weights = weights});
        std::ofstream(out / (prefix + ".h")) << c.header;
        std::ofstream(out / (prefix + ".c")) << c.source;
    }
    return 0;
} catch (const std::exception& e) {
    std::fprintf(stderr, "maskrl-export-cue: %s\n", e.what());
    return 1;
}
