// maskrl-demo: the smallest masked-RL experiment. Trains PPO on LavaGrid twice, with and
// without the action mask, and prints how many steps each needed to succeed 90 % of the time.
#include <algorithm>
#include <cstdio>
#include <vector>

#include <maskrl/envs/lava_grid.hpp>
#include <maskrl/maskrl.hpp>

namespace {

struct Outcome {
    long long steps = 0;
    double success = 0;
};

Outcome train(bool masked, long long budget) {
    maskrl::Ppo<maskrl::envs::LavaGrid> trainer(
        maskrl::envs::LavaGrid(masked),
        {.n_envs = 8, .n_steps = 64, .batch_size = 128, .n_epochs = 4, .gamma = 0.98f,
         .ent_coef = 0.01f, .learning_rate = 1e-3f},
        21);
    std::vector<char> recent;
    double rate = 0;
    while (trainer.total_steps() < budget) {
        for (const auto& e : trainer.iterate().episodes) recent.push_back(e.success);
        if (recent.size() >= 50) {
            rate = std::count(recent.end() - 50, recent.end(), 1) / 50.0;
            if (rate >= 0.9) break;
        }
    }
    return {trainer.total_steps(), rate};
}

}  // namespace

int main() {
    const long long budget = 200'000;
    std::printf("LavaGrid (7x7, lava maze), PPO, seed 21, budget %lld steps\n", budget);
    std::printf("%-10s %12s %22s\n", "mask", "steps", "success (last 50 ep.)");
    for (bool masked : {true, false}) {
        const Outcome o = train(masked, budget);
        std::printf("%-10s %12lld %21.0f%%\n", masked ? "on" : "off", o.steps, 100 * o.success);
    }
}
