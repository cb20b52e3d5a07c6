// Othello: the rules (legal moves, turned discs, passing, the end), a mask of 65 actions, and a
// short Maskable PPO run that must beat the random opponent without one illegal move.
#include <doctest/doctest.h>

#include <array>
#include <bit>

#include "maskrl/envs/othello.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/ppo.hpp"

using namespace maskrl;
using envs::Othello;
using envs::OthelloOpponent;

TEST_CASE("othello: opening moves, turned discs, and the mask of 65 actions") {
    Othello game;
    std::array<float, Othello::observation_size> obs{};
    game.reset(1, obs);
    // black's four opening moves: d3, c4, f5, e6 (squares 19, 26, 37, 44)
    const std::uint64_t legal = Othello::legal_moves(game.agent_discs(), game.opponent_discs());
    CHECK(legal == (std::uint64_t{1} << 19 | std::uint64_t{1} << 26 | std::uint64_t{1} << 37 |
                    std::uint64_t{1} << 44));
    const Mask<65> mask = game.action_mask();
    CHECK(mask.count() == 4);
    CHECK_FALSE(mask.allowed(Othello::pass));
    CHECK(obs[128 + 19] == 1.0f);
    CHECK(Othello::flips(game.agent_discs(), game.opponent_discs(), 19) == std::uint64_t{1} << 27);
    CHECK_THROWS_AS(game.step(0, obs), std::invalid_argument);            // not legal
    CHECK_THROWS_AS(game.step(Othello::pass, obs), std::invalid_argument);  // moves exist
    game.step(19, obs);
    // black played and turned one disc; white replied, turning at least one
    CHECK(std::popcount(game.agent_discs()) + std::popcount(game.opponent_discs()) == 6);
}

TEST_CASE("othello: a player without a move passes, a full game ends with the disc count") {
    // random games against the greedy opponent until one has a pass (passes are rare: the
    // bound is far above the games it takes), each checked to its end
    Othello game(OthelloOpponent::greedy);
    std::array<float, Othello::observation_size> obs{};
    Rng rng(4);
    int passes = 0, games = 0;
    while (passes == 0) {
        REQUIRE(games < 500);
        game.reset(static_cast<std::uint64_t>(3 + games), obs);
        ++games;
        StepResult r;
        int steps = 0;
        while (!r.terminated) {
            const Mask<65> m = game.action_mask();
            REQUIRE(m.any());
            if (m.allowed(Othello::pass)) {
                CHECK(m.count() == 1);  // pass only when nothing else is legal
                ++passes;
            }
            int pick = static_cast<int>(rng.below(static_cast<std::uint64_t>(m.count())));
            int action = 0;
            for (int a = 0; a < 65; ++a)
                if (m.allowed(a) && pick-- == 0) action = a;
            r = game.step(action, obs);
            ++steps;
            REQUIRE(steps < 100);
        }
        const int diff = std::popcount(game.agent_discs()) - std::popcount(game.opponent_discs());
        CHECK(r.reward == (diff > 0 ? 1.0f : diff < 0 ? -1.0f : 0.0f));
        CHECK(game.success() == (diff > 0));
    }
    MESSAGE("the first pass came in game ", games);
    CHECK(passes > 0);
}

TEST_CASE("othello: 20 000 steps of masked PPO beat the random opponent, no illegal move") {
    Ppo<Othello> model(Othello(OthelloOpponent::random),
                       {.n_envs = 16, .n_steps = 128, .batch_size = 512, .n_epochs = 4,
                        .ent_coef = 0.01f, .network = {{256, 256}, {256, 256}, Activation::relu}},
                       1);
    while (model.total_steps() < 20'000) model.iterate();  // an illegal move would throw
    const EvaluationResult r = evaluate(model.policy(), Othello(OthelloOpponent::random),
                                        {.episodes = 300, .seed = 77, .deterministic = false});
    CHECK(r.invalid_actions == 0);
    // measured: 68 % of 500 games, where the untrained policy (uniform over the legal moves)
    // wins 44.8 % of 2 000; 300 games give a binomial standard error under 3 points, and 58 %
    // is more than 3 of them below the measured rate
    CHECK(r.success_rate() >= 0.58);
    const ActorCritic uniform(Othello::observation_size, Othello::action_count, {});
    const EvaluationResult u = evaluate(uniform, Othello(OthelloOpponent::random),
                                        {.episodes = 300, .seed = 77, .deterministic = false});
    CHECK(r.success_rate() > u.success_rate() + 0.1);
}
