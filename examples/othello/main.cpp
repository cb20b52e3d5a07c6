// maskrl-othello: Maskable PPO learns Othello (65 actions, the legal moves changing every
// turn) against a random and against a greedy opponent, and reports its win rates against
// both. Every illegal move would stop the run: the environment refuses it.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdint>
#include <cstdio>

#include <maskrl/envs/othello.hpp>
#include <maskrl/evaluate.hpp>
#include <maskrl/ppo.hpp>

namespace {

using maskrl::envs::Othello;
using maskrl::envs::OthelloOpponent;

const char* name(OthelloOpponent o) { return o == OthelloOpponent::random ? "random" : "greedy"; }

maskrl::ActorCritic train(OthelloOpponent opponent, long long steps, std::uint64_t seed) {
    maskrl::Ppo<Othello> model(Othello(opponent),
                               {.n_envs = 16, .n_steps = 128, .batch_size = 512, .n_epochs = 4,
                                .ent_coef = 0.01f,
                                .network = {{256, 256}, {256, 256}, maskrl::Activation::relu}},
                               seed);
    const auto start = std::chrono::steady_clock::now();
    long long games = 0;
    while (model.total_steps() < steps) games += model.iterate().episodes.size();
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    // Othello::step throws on an illegal move, so finishing means none was played
    std::printf("trained against the %s opponent: %lld steps, %lld games, no illegal move, "
                "%.1f s\n",
                name(opponent), model.total_steps(), games, secs);
    return model.policy();
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"maskrl-othello: Maskable PPO on Othello against random and greedy opponents"};
    long long steps = 300'000;
    std::uint64_t seed = 1;
    int games = 1000;
    app.add_option("--steps", steps, "training steps per agent")
        ->check(CLI::Range(1LL, 1LL << 34))
        ->capture_default_str();
    app.add_option("--seed", seed, "training seed")->capture_default_str();
    app.add_option("--games", games, "evaluation games per opponent")
        ->check(CLI::Range(1, 1'000'000))
        ->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    try {
        std::printf("| agent trained against | plays | opponent | win | draw | loss | illegal "
                    "moves |\n|---|---|---|---|---|---|---|\n");
        for (const OthelloOpponent trained_on : {OthelloOpponent::random, OthelloOpponent::greedy}) {
            const maskrl::ActorCritic agent = train(trained_on, steps, seed);
            for (const bool deterministic : {false, true})
                for (const OthelloOpponent against :
                     {OthelloOpponent::random, OthelloOpponent::greedy}) {
                    const maskrl::EvaluationResult r =
                        maskrl::evaluate(agent, Othello(against),
                                         {.episodes = games, .seed = seed + 1000,
                                          .deterministic = deterministic});
                    int wins = 0, draws = 0;
                    for (double g : r.returns) {
                        wins += g > 0;
                        draws += g == 0;
                    }
                    std::printf("| %s | %s | %s | %.1f %% | %.1f %% | %.1f %% | %lld |\n",
                                name(trained_on), deterministic ? "greedy" : "sampled",
                                name(against), 100.0 * wins / games, 100.0 * draws / games,
                                100.0 * (games - wins - draws) / games, r.invalid_actions);
                }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "maskrl-othello: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
