// The training loop with an MLP policy: the one file that instantiates Ppo<NavEnv>'s training.
#include "train_loop.hpp"

namespace nav_example {

void train_with_mlp(const maskrl::envs::nav::NavConfig& env, const maskrl::PpoConfig& ppo,
                    const TrainSettings& s, const fs::path& out, double progress_seconds,
                    const TrainControl& control) {
    maskrl::Ppo<NavEnv> trainer(NavEnv(env), ppo, s.seed,
                                {.reducer = control.ranks, .check_every = 10});
    run_training(trainer, s, out, progress_seconds, control);
}

}  // namespace nav_example
