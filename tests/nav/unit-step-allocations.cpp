// NavEnv::step allocates nothing: every mask kind, both kinematic contact models, on the last
// curriculum stage's maps (25 obstacles), episodes cut at 500 steps so that many maps and
// starts are seen, driven mostly forward: unmasked, the robot runs into obstacles; masked, the
// mask rules actions out.
// Counted by tests/count_allocations.hpp (operator new and malloc).
// Resets are left out of the count: drawing a map may allocate.
#include <doctest/doctest.h>

#include <array>
#include <vector>

#include "../count_allocations.hpp"
#include "maskrl/envs/nav/nav_env.hpp"
#include "maskrl/random.hpp"

namespace {
auto& allocations = test_allocations::count;
}  // namespace

TEST_CASE("nav env: a step allocates nothing, with every mask and both contact models") {
    using namespace maskrl::envs::nav;
    for (const MaskKind kind : {MaskKind::none, MaskKind::simple, MaskKind::advanced}) {
        for (const ContactModel contact : {ContactModel::axes, ContactModel::rigid}) {
            CAPTURE(to_string(kind));
            CAPTURE(static_cast<int>(contact));
            NavEnv env({.difficulty = training_curriculum[5].difficulty,
                        .step_limit = 500,
                        .mask = kind,
                        .contact = contact});
            std::array<float, NavEnv::observation_size> obs{};
            maskrl::Rng rng(29);
            env.reset(rng(), obs);
            long long in_steps = 0;
            int steps = 0, episodes = 0, touched = 0, restricted = 0;
            for (; steps < 6000; ++steps) {
                const maskrl::Mask<5> mask = env.action_mask();
                restricted += mask == maskrl::Mask<5>::all() ? 0 : 1;
                // forward three times in four where allowed (a random walk hardly leaves
                // its start), else a uniformly random allowed action
                int action = forward;
                if (!mask[forward] || rng.below(4) == 0) do {
                        action = static_cast<int>(rng.below(5));
                    } while (!mask[action]);
                const long long before = allocations.load();
                const maskrl::StepResult r = env.step(action, obs);
                in_steps += allocations.load() - before;
                touched += env.touch().left || env.touch().right ? 1 : 0;
                if (r.terminated || r.truncated) {
                    env.reset(rng(), obs);
                    ++episodes;
                }
            }
            // the counter sees an allocation of the kind a step could make
            const long long before = allocations.load();
            std::vector<float> scratch(static_cast<std::size_t>(steps));
            CHECK(allocations.load() == before + 1);
            CAPTURE(touched);
            CAPTURE(restricted);
            CHECK(in_steps == 0);
            // the count covers episode ends, contact (unmasked) and the masks' rules (masked)
            CHECK(episodes >= 10);
            if (kind == MaskKind::none)
                CHECK(touched > 0);
            else
                CHECK(restricted > 0);
        }
    }
}
