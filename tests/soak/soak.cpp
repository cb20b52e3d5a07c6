// Soak: a long random drive (asserting the robot never overlaps an obstacle) and a long
// training run, printing resident memory as they go. Build with -DMASKRL_SANITIZE=ON to run it
// under ASan + UBSan. Not part of ctest: scripts/soak.sh runs it.
// Usage: maskrl-soak DRIVE_STEPS TRAIN_ITERATIONS
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include <maskrl/envs/nav/nav_env.hpp>
#include <maskrl/maskrl.hpp>

namespace {

long resident_kib() {
    std::ifstream statm("/proc/self/statm");
    long pages = 0, resident = 0;
    statm >> pages >> resident;
    return resident * 4;
}

}  // namespace

int main(int argc, char** argv) {
    using namespace maskrl;
    using namespace maskrl::envs::nav;
    const long long drive_steps = argc > 1 ? std::atoll(argv[1]) : 2'000'000;
    const int iterations = argc > 2 ? std::atoi(argv[2]) : 200;

    NavConfig config = NavConfig::training();
    config.difficulty_sampler = [](Rng& rng) {
        return rng.below(2) ? training_curriculum[5].difficulty : training_curriculum[4].difficulty;
    };
    NavEnv env(config);
    float obs[NavEnv::observation_size];
    Rng rng(99);
    env.reset(1, obs);
    long long episodes = 0, overlaps = 0;
    long first_rss = resident_kib(), peak_rss = first_rss;
    for (long long t = 1; t <= drive_steps; ++t) {
        const Mask<5> mask = env.action_mask();
        int action = 0;
        do action = static_cast<int>(rng.below(5));
        while (!mask[action]);
        const StepResult r = env.step(action, obs);
        if (robot_overlaps(env.pose(), env.world())) ++overlaps;
        if (r.terminated || r.truncated) {
            ++episodes;
            env.reset(rng(), obs);
        }
        if (t % (drive_steps / 10) == 0) {
            peak_rss = std::max(peak_rss, resident_kib());
            std::printf("drive: %lld steps, %lld episodes, %lld overlaps, rss %ld KiB\n", t,
                        episodes, overlaps, resident_kib());
            std::fflush(stdout);
        }
    }
    const long drive_rss = resident_kib();

    PpoConfig ppo{.n_envs = 8, .n_steps = 256, .batch_size = 512, .n_epochs = 2};
    ppo.network = {{64, 64}, {64, 64}, Activation::tanh};
    Ppo<NavEnv> trainer(NavEnv(config), ppo, 5);
    long train_start_rss = 0, train_mid_rss = 0;
    for (int i = 1; i <= iterations; ++i) {
        const IterationStats s = trainer.iterate();
        if (i == 10) train_start_rss = resident_kib();
        if (i == iterations / 2) train_mid_rss = resident_kib();
        if (i % (iterations / 10 > 0 ? iterations / 10 : 1) == 0) {
            peak_rss = std::max(peak_rss, resident_kib());
            std::printf("train: iteration %d, %lld steps, entropy %.3f, rss %ld KiB\n", i,
                        s.total_steps, s.entropy, resident_kib());
            std::fflush(stdout);
        }
    }
    const long end_rss = resident_kib();
    std::printf("soak: %lld drive steps (%lld overlaps), %d training iterations; rss %ld KiB at "
                "start, %ld after the drive, %ld after 10 iterations, %ld half way, %ld at the end "
                "(peak %ld)\n",
                drive_steps, overlaps, iterations, first_rss, drive_rss, train_start_rss,
                train_mid_rss, end_rss, peak_rss);
    // flat memory: the second half of training must not grow by more than 10 % (the first
    // half lets allocator caches, and under ASan its quarantine, fill up)
    const bool flat = train_mid_rss == 0 || end_rss <= train_mid_rss * 11 / 10;
    if (!flat) std::printf("soak: memory grew in the second half of training\n");
    return overlaps == 0 && flat ? 0 : 1;
}
