// The training loop with a GRU policy: the one file that instantiates RecurrentPpo<NavEnv>'s
// training.
#include "train_loop.hpp"

namespace nav_example {

void train_with_gru(const maskrl::envs::nav::NavConfig& env, const maskrl::PpoConfig& ppo,
                    const TrainSettings& s, const fs::path& out, double progress_seconds,
                    const TrainControl& control) {
    maskrl::RecurrentPpo<NavEnv> trainer(NavEnv(env), ppo, s.gru, s.seed);
    run_training(trainer, s, out, progress_seconds, control);
}

}  // namespace nav_example
