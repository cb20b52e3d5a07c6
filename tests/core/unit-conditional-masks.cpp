// Conditional masks (a component's mask follows the choices before it) on the UnitCommands
// task, against sb3-contrib's flat product mask and against no mask.
#include <doctest/doctest.h>

#include "maskrl/envs/unit_commands.hpp"
#include "maskrl/evaluate.hpp"
#include "maskrl/ppo.hpp"

using namespace maskrl;
using envs::UnitCommands;
using envs::UnitMasking;

namespace {

// Trains 8 192 steps; returns the evaluation's mean return (200 episodes) and whether any
// training episode had a negative return (only an illegal order gives one).
template <UnitMasking M>
std::pair<double, bool> train_and_evaluate(std::uint64_t seed) {
    const UnitCommands<M> env;
    Ppo<UnitCommands<M>> model(env,
                               {.n_envs = 8, .n_steps = 128, .batch_size = 256, .n_epochs = 4,
                                .gamma = 0.5f, .ent_coef = 0.01f, .learning_rate = 1e-3f},
                               seed);
    bool illegal = false;
    while (model.total_steps() < 8192)
        for (const EpisodeRecord& e : model.iterate().episodes) illegal |= e.episode_return < 0;
    return {evaluate(model.policy(), env, {.episodes = 200, .seed = 1000 + seed}).mean_return(),
            illegal};
}

}  // namespace

TEST_CASE("conditional masks: no illegal order is ever sampled, and they learn far faster than a "
          "product mask or none") {
    // Measured (seeds 1 and 2): conditional 31.9 / 31.3 of 32, product 9.4 / 9.6, none
    // 8.4 / 8.7; the margin of 10 leaves room for another compiler's rounding.
    for (std::uint64_t seed : {1, 2}) {
        CAPTURE(seed);
        const auto [conditional, conditional_illegal] =
            train_and_evaluate<UnitMasking::conditional>(seed);
        const auto [product, product_illegal] = train_and_evaluate<UnitMasking::product>(seed);
        const auto [none, none_illegal] = train_and_evaluate<UnitMasking::none>(seed);
        CHECK_FALSE(conditional_illegal);
        CHECK(product_illegal);  // the flat mask cannot rule out a unit's illegal command
        CHECK(none_illegal);
        CHECK(conditional > product + 10);
        CHECK(conditional > none + 10);
    }
}

TEST_CASE("conditional masks: an empty component mask names the environment, component and step") {
    struct NoSecondChoice : UnitCommands<UnitMasking::conditional> {
        void action_mask(std::span<const int>, int component, std::span<bool> mask) const {
            if (component == 1)
                for (bool& b : mask) b = false;
        }
    };
    Ppo<NoSecondChoice> model(NoSecondChoice{}, {.n_envs = 2, .n_steps = 8, .batch_size = 8}, 1);
    CHECK_THROWS_WITH_AS(model.iterate(),
                         doctest::Contains("every choice of component 1 is masked in environment 0 "
                                           "at step 0"),
                         AllMaskedError);
}
