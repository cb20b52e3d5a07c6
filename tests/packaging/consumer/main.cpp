// Trains a masked policy on the bundled LavaGrid for a few iterations: proves the headers,
// the include path and the Eigen dependency all arrive through the maskrl::maskrl target.
#include <cstdio>

#include <maskrl/envs/lava_grid.hpp>
#include <maskrl/maskrl.hpp>

int main() {
    maskrl::Ppo<maskrl::envs::LavaGrid> trainer(
        maskrl::envs::LavaGrid(true), {.n_envs = 4, .n_steps = 32, .batch_size = 64}, 1);
    const maskrl::IterationStats stats = trainer.iterate();
    std::printf("consumer ok: %lld steps, entropy %.3f\n", stats.total_steps, stats.entropy);
    return stats.total_steps == 128 ? 0 : 1;
}
