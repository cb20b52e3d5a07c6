// The harvest task's rules, case by case: the maps, moves, harvests, returns, production,
// attacks, the mask, invalid actions, the episode limit, the observation planes, determinism
// and an allocation-free step.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <string>
#include <vector>

#include "../count_allocations.hpp"
#include "maskrl/envs/harvest.hpp"
#include "maskrl/random.hpp"

namespace {

auto& allocations = test_allocations::count;

using maskrl::envs::Harvest;
using maskrl::envs::HarvestAction;
using maskrl::envs::HarvestUnitType;

enum Direction { up = 0, right = 1, down = 2, left = 3 };
constexpr int produce_worker = 3;  // the produce-type component's value for a worker

/// A harvest episode with its observation buffer, driven one order at a time.
struct Game {
    Harvest env;
    std::vector<float> obs;
    maskrl::StepResult last;
    double total = 0;

    explicit Game(int size = 4, bool masked = true) : env({.map_size = size, .masked = masked}) {
        obs.resize(static_cast<std::size_t>(env.observation_size()));
        env.reset(0, obs);
    }
    int cell(int x, int y) const { return y * env.size() + x; }
    /// Issues `type` to the unit at (x, y), `direction` for every direction component.
    maskrl::StepResult order(int x, int y, HarvestAction type, int direction = up,
                             int produce_type = produce_worker, int target = 0) {
        const int t = static_cast<int>(type);
        const std::array<int, 8> a = {cell(x, y), t, direction, direction, direction,
                                      direction, produce_type, target};
        last = env.step(a, obs);
        total += last.reward;
        return last;
    }
    maskrl::StepResult wait() { return order(0, 0, HarvestAction::none); }  // a resource: invalid
    float plane(int p, int x, int y) const {
        const int hw = env.size() * env.size();
        return obs[static_cast<std::size_t>(p * hw + cell(x, y))];
    }
};

void check_unit(const Harvest& env, int x, int y, HarvestUnitType type, int owner, int hp,
                int carried = 0) {
    CAPTURE(x);
    CAPTURE(y);
    const auto& c = env.cell(x, y);
    CHECK(c.type == type);
    CHECK(c.owner == owner);
    CHECK(c.hit_points == hp);
    CHECK(c.carried == carried);
}

}  // namespace

TEST_CASE("harvest: the four maps as the study lays them out") {
    using T = HarvestUnitType;
    struct Expected {
        int size, r0x, r0y, r0, r1x, r1y, r1, bx, by, wx, wy, ebx, eby, ewx, ewy;
    };
    for (const Expected& m : {Expected{4, 0, 0, 20, 3, 3, 20, 2, 1, 1, 1, 1, 2, 2, 2},
                              Expected{10, 0, 0, 20, 9, 9, 20, 2, 1, 1, 1, 7, 8, 8, 8},
                              Expected{16, 0, 1, 20, 15, 14, 25, 2, 2, 1, 1, 13, 13, 14, 14},
                              Expected{24, 0, 1, 20, 23, 22, 25, 2, 2, 1, 1, 21, 21, 22, 22}}) {
        CAPTURE(m.size);
        Game g(m.size);
        check_unit(g.env, m.r0x, m.r0y, T::resource, -1, 1, m.r0);
        check_unit(g.env, m.r1x, m.r1y, T::resource, -1, 1, m.r1);
        check_unit(g.env, m.bx, m.by, T::base, 0, Harvest::base_hit_points);
        check_unit(g.env, m.wx, m.wy, T::worker, 0, Harvest::worker_hit_points);
        check_unit(g.env, m.ebx, m.eby, T::base, 1, Harvest::base_hit_points);
        check_unit(g.env, m.ewx, m.ewy, T::worker, 1, Harvest::worker_hit_points);
        int units = 0;
        for (int i = 0; i < m.size * m.size; ++i) units += g.env.cell(i).type != T::empty;
        CHECK(units == 6);
        CHECK(g.env.stock(0) == 5);
        CHECK(g.env.stock(1) == 5);
        const int hw = m.size * m.size;
        CHECK(g.env.observation_size() == 27 * hw);
        CHECK(g.env.observation_shape() == maskrl::GridShape{27, m.size, m.size});
        CHECK(g.env.action_space() ==
              maskrl::ActionSpace::multi_discrete({hw, 6, 4, 4, 4, 4, 7, hw}));
    }
    CHECK_THROWS_WITH_AS(Harvest({.map_size = 8}),
                         "Harvest: map_size = 8, expected 4, 10, 16 or 24", std::invalid_argument);
}

TEST_CASE("harvest: a move is blocked by units, resources and the edge, and is no invalid action") {
    Game g;  // worker (1,1); base (2,1) right of it, enemy base (1,2) below
    for (const int d : {right, down}) {
        CAPTURE(d);
        const auto r = g.order(1, 1, HarvestAction::move, d);
        CHECK(g.env.cell(1, 1).type == HarvestUnitType::worker);
        CHECK(r.invalid_actions == 0);
    }
    g.order(1, 1, HarvestAction::move, up);  // to (1,0)
    CHECK(g.env.cell(1, 0).type == HarvestUnitType::worker);
    CHECK(g.env.cell(1, 1).type == HarvestUnitType::empty);
    g.order(1, 0, HarvestAction::move, up);    // off the grid
    g.order(1, 0, HarvestAction::move, left);  // the resource at (0,0)
    CHECK(g.env.cell(1, 0).type == HarvestUnitType::worker);
    CHECK(g.env.cell(0, 0).type == HarvestUnitType::resource);
    g.order(2, 1, HarvestAction::move, up);  // a base does not move
    CHECK(g.env.cell(2, 1).type == HarvestUnitType::base);
    CHECK(g.env.cell(2, 0).type == HarvestUnitType::empty);
    CHECK(g.env.invalid_actions() == 0);
    CHECK(g.total == 0);
}

TEST_CASE("harvest: harvesting needs an adjacent resource and empty hands, and pays +1") {
    Game g;
    CHECK(g.order(1, 1, HarvestAction::harvest, left).reward == 0);  // (0,1) is empty
    CHECK(g.order(1, 1, HarvestAction::harvest, up).reward == 0);    // (1,0) is empty
    g.order(1, 1, HarvestAction::move, up);
    CHECK(g.order(1, 0, HarvestAction::harvest, up).reward == 0);  // off the grid
    CHECK(g.order(1, 0, HarvestAction::harvest, left).reward == 1);
    CHECK(g.env.cell(1, 0).carried == 1);
    CHECK(g.env.cell(0, 0).carried == 19);
    // carrying its one resource, it cannot harvest again
    CHECK(g.order(1, 0, HarvestAction::harvest, left).reward == 0);
    CHECK(g.env.cell(1, 0).carried == 1);
    CHECK(g.env.cell(0, 0).carried == 19);
    // a base does not harvest
    Game h(16);  // base (2,2), resource (0,1): not adjacent; worker (1,1) is
    CHECK(h.order(2, 2, HarvestAction::harvest, left).reward == 0);
    CHECK(h.order(1, 1, HarvestAction::harvest, left).reward == 1);
}

TEST_CASE("harvest: returning needs a load and an adjacent own base, and pays +1") {
    Game g;
    CHECK(g.order(1, 1, HarvestAction::ret, right).reward == 0);  // nothing carried
    g.order(1, 1, HarvestAction::move, up);
    g.order(1, 0, HarvestAction::harvest, left);
    CHECK(g.order(1, 0, HarvestAction::ret, right).reward == 0);  // (2,0): no base
    CHECK(g.order(1, 0, HarvestAction::ret, down).reward == 0);   // (1,1): empty
    g.order(1, 0, HarvestAction::move, down);
    CHECK(g.order(1, 1, HarvestAction::ret, down).reward == 0);  // the enemy's base
    CHECK(g.env.cell(1, 1).carried == 1);
    CHECK(g.order(1, 1, HarvestAction::ret, right).reward == 1);
    CHECK(g.env.cell(1, 1).carried == 0);
    CHECK(g.env.stock(0) == 6);
    CHECK(g.env.stock(1) == 5);
}

TEST_CASE("harvest: a scripted worker uses up the near patch for 40, then earns nothing") {
    Game g;
    // up, harvest left, down, return right: 2 reward every 4 steps, 20 times
    for (int cycle = 0; cycle < 20; ++cycle) {
        g.order(1, 1, HarvestAction::move, up);
        CHECK(g.order(1, 0, HarvestAction::harvest, left).reward == 1);
        g.order(1, 0, HarvestAction::move, down);
        CHECK(g.order(1, 1, HarvestAction::ret, right).reward == 1);
    }
    CHECK(g.total == 40);
    CHECK(g.env.steps() == 80);
    CHECK(g.env.cell(0, 0).type == HarvestUnitType::empty);  // the patch is gone
    CHECK(g.env.stock(0) == 25);
    g.order(1, 1, HarvestAction::move, up);
    CHECK(g.order(1, 0, HarvestAction::harvest, left).reward == 0);
    while (!g.last.truncated) g.order(1, 0, HarvestAction::none);
    CHECK(g.total == 40);
    CHECK(g.env.steps() == 200);
}

TEST_CASE("harvest: a base makes a worker in 5 steps for 1 resource on a cell it keeps free") {
    Game g;  // base (2,1): up (2,0) and right (3,1) free, down an enemy worker, left ours
    g.order(2, 1, HarvestAction::produce, up, /*produce_type=*/0);  // a resource: no-op
    g.order(2, 1, HarvestAction::produce, down);                    // occupied: no-op
    g.order(2, 1, HarvestAction::produce, left);                    // occupied: no-op
    CHECK(g.env.stock(0) == 5);
    CHECK(g.env.idle_own_unit(g.cell(2, 1)));
    g.order(2, 1, HarvestAction::produce, up);
    CHECK(g.env.stock(0) == 4);  // paid when ordered
    CHECK(g.env.cell(2, 1).action == HarvestAction::produce);
    CHECK_FALSE(g.env.idle_own_unit(g.cell(2, 1)));
    CHECK(g.env.cell(2, 0).reserved);
    // the worker cannot take the kept cell: (1,1) -> (1,0), then (2,0) is refused
    g.order(1, 1, HarvestAction::move, up);
    g.order(1, 0, HarvestAction::move, right);
    CHECK(g.env.cell(1, 0).type == HarvestUnitType::worker);
    g.order(1, 0, HarvestAction::none);
    CHECK(g.env.cell(2, 0).type == HarvestUnitType::empty);  // 4 steps done: not yet
    g.order(1, 0, HarvestAction::none);
    check_unit(g.env, 2, 0, HarvestUnitType::worker, 0, 1);  // the 5th step's end
    CHECK(g.env.idle_own_unit(g.cell(2, 0)));
    CHECK(g.env.idle_own_unit(g.cell(2, 1)));
    CHECK_FALSE(g.env.cell(2, 0).reserved);
    CHECK(g.total == 0);
}

TEST_CASE("harvest: production stops when the stock is spent") {
    Game g(10);  // base (2,1); free around it: up (2,0), right (3,1), down (2,2)
    const auto produce_and_wait = [&](int d) {
        g.order(2, 1, HarvestAction::produce, d);
        for (int k = 0; k < 4; ++k) g.order(1, 1, HarvestAction::none);
    };
    produce_and_wait(up);
    produce_and_wait(right);
    produce_and_wait(down);
    g.order(2, 2, HarvestAction::move, down);  // to (2,3)
    produce_and_wait(down);
    g.order(3, 1, HarvestAction::move, right);  // to (4,1)
    produce_and_wait(right);
    CHECK(g.env.stock(0) == 0);
    g.order(2, 2, HarvestAction::move, left);  // (1,2): frees (2,2)
    CHECK(g.env.cell(2, 2).type == HarvestUnitType::empty);
    g.order(2, 1, HarvestAction::produce, down);  // no resource left: a no-op
    CHECK(g.env.idle_own_unit(g.cell(2, 1)));
    CHECK_FALSE(g.env.cell(2, 2).reserved);
    int workers = 0;
    for (int i = 0; i < 100; ++i)
        workers += g.env.cell(i).type == HarvestUnitType::worker && g.env.cell(i).owner == 0;
    CHECK(workers == 6);
}

TEST_CASE("harvest: a worker attacks an adjacent enemy, the game ends with the last one") {
    Game g;  // our worker (1,1); the enemy base (1,2) below it, its worker (2,2) diagonal
    g.order(1, 1, HarvestAction::attack, up, produce_worker, g.cell(2, 2));  // diagonal: no-op
    CHECK(g.env.cell(2, 2).hit_points == 1);
    g.order(1, 1, HarvestAction::attack, up, produce_worker, g.cell(2, 1));  // our base: no-op
    CHECK(g.env.cell(2, 1).hit_points == Harvest::base_hit_points);
    g.order(2, 1, HarvestAction::attack, up, produce_worker, g.cell(2, 2));  // a base: no-op
    CHECK(g.env.cell(2, 2).hit_points == 1);
    for (int k = 1; k <= Harvest::base_hit_points; ++k) {
        g.order(1, 1, HarvestAction::attack, up, produce_worker, g.cell(1, 2));
        CHECK(g.env.cell(1, 2).hit_points == Harvest::base_hit_points - k);
    }
    CHECK(g.env.cell(1, 2).type == HarvestUnitType::empty);
    CHECK_FALSE(g.last.terminated);
    g.order(1, 1, HarvestAction::move, down);
    const auto r = g.order(1, 2, HarvestAction::attack, up, produce_worker, g.cell(2, 2));
    CHECK(g.env.cell(2, 2).type == HarvestUnitType::empty);
    CHECK(r.terminated);
    CHECK(g.total == 0);
    // no enemy left: the attack-target component stays open (a component must allow something)
    maskrl::MaskBuffer mask(static_cast<std::size_t>(g.env.action_space().size()));
    g.env.action_mask(mask);
    const std::span<const bool> all = mask;
    CHECK(std::all_of(all.end() - 16, all.end(), [](bool b) { return b; }));
    CHECK(std::count(all.begin(), all.begin() + 16, true) == 2);  // our base and worker
}

TEST_CASE("harvest: the mask opens exactly our idle units and the enemy's cells") {
    Game g;
    const int hw = 16, target_at = hw + 6 + 16 + 7;
    const auto mask_now = [&] {
        std::vector<char> m;
        maskrl::MaskBuffer buffer(static_cast<std::size_t>(g.env.action_space().size()));
        const std::span<bool> s = buffer;
        std::fill(s.begin(), s.end(), true);
        g.env.action_mask(s);
        m.assign(s.begin(), s.end());
        return m;
    };
    auto m = mask_now();
    for (int i = 0; i < hw; ++i) {
        CAPTURE(i);
        CHECK(m[i] == (i == g.cell(1, 1) || i == g.cell(2, 1)));
        CHECK(m[target_at + i] == (i == g.cell(1, 2) || i == g.cell(2, 2)));
    }
    for (int a = hw; a < target_at; ++a) CHECK(m[a]);
    g.order(2, 1, HarvestAction::produce, up);
    m = mask_now();
    CHECK_FALSE(m[g.cell(2, 1)]);  // busy
    CHECK(m[g.cell(1, 1)]);
    // no mask: every entry open
    Game open(4, false);
    open.order(2, 1, HarvestAction::produce, up);
    const std::vector<char> all(static_cast<std::size_t>(open.env.action_space().size()), 1);
    maskrl::MaskBuffer buffer(all.size());
    const std::span<bool> s = buffer;
    std::fill(s.begin(), s.end(), true);
    open.env.action_mask(s);
    CHECK(std::vector<char>(s.begin(), s.end()) == all);
}

TEST_CASE("harvest: without a mask, a source cell with no idle unit of ours is counted") {
    Game g(4, false);
    g.order(2, 1, HarvestAction::produce, up);
    CHECK(g.last.invalid_actions == 0);
    const auto before = g.env.stock(0);
    // busy base, a resource, an empty cell, the enemy's base, the enemy's worker
    const std::array<std::pair<int, int>, 5> cells = {{{2, 1}, {0, 0}, {3, 0}, {1, 2}, {2, 2}}};
    for (const auto& [x, y] : cells) {
        CAPTURE(x);
        CAPTURE(y);
        const auto r = g.order(x, y, HarvestAction::move, left);
        CHECK(r.invalid_actions == 1);
        CHECK(r.reward == 0);
    }
    CHECK(g.env.invalid_actions() == 5);
    CHECK(g.env.stock(0) == before);
    CHECK(g.env.cell(2, 2).type == HarvestUnitType::worker);  // the enemy's did not move
    // an order our idle unit cannot carry out is a no-op, not counted
    CHECK(g.order(1, 1, HarvestAction::ret, right).invalid_actions == 0);
    CHECK(g.env.invalid_actions() == 5);
    g.env.reset(1, g.obs);
    CHECK(g.env.invalid_actions() == 0);
}

TEST_CASE("harvest: an action the game cannot hold is refused by name, and changes nothing") {
    Game g(10, false);
    const auto refused = [&](std::vector<int> a, const std::string& message) {
        CAPTURE(message);
        CHECK_THROWS_WITH_AS(g.env.step(a, g.obs), doctest::Contains(message.c_str()),
                             std::invalid_argument);
    };
    const int worker = 1 * 10 + 1;
    refused({worker, 1, 0, 0, 0, 0, 3}, "an action of 7 components, expected 8");
    refused({worker, 1, 0, 0, 0, 0, 3, 0, 0}, "an action of 9 components, expected 8");
    refused({100, 1, 0, 0, 0, 0, 3, 0}, "component 0 (source) = 100, expected 0 to 99");
    refused({-1, 1, 0, 0, 0, 0, 3, 0}, "component 0 (source) = -1, expected 0 to 99");
    refused({worker, 6, 0, 0, 0, 0, 3, 0}, "component 1 (action type) = 6, expected 0 to 5");
    refused({worker, 1, 4, 0, 0, 0, 3, 0}, "component 2 (move direction) = 4, expected 0 to 3");
    refused({worker, 4, 0, 0, 0, -2, 3, 0}, "component 5 (produce direction) = -2");
    refused({worker, 4, 0, 0, 0, 0, 7, 0}, "component 6 (produce type) = 7, expected 0 to 6");
    refused({worker, 5, 0, 0, 0, 0, 3, 100}, "component 7 (attack target) = 100, expected 0 to 99");
    CHECK(g.env.steps() == 0);
    CHECK(g.env.invalid_actions() == 0);
    CHECK(g.env.cell(1, 1).type == HarvestUnitType::worker);
}

TEST_CASE("harvest: episodes are truncated after 200 steps, whatever is ordered") {
    Game g;
    for (int k = 1; k < 200; ++k) CHECK_FALSE(g.wait().truncated);
    const auto r = g.wait();
    CHECK(r.truncated);
    CHECK_FALSE(r.terminated);
    CHECK(g.env.invalid_actions() == 200);
}

TEST_CASE("harvest: the observation planes, channel-major") {
    Game g;
    const int hw = 16;
    CHECK(g.obs.size() == static_cast<std::size_t>(27 * hw));
    // five ones per cell, one in each group
    for (int i = 0; i < hw; ++i) {
        float sum = 0;
        for (int p = 0; p < 27; ++p) sum += g.obs[static_cast<std::size_t>(p * hw + i)];
        CHECK(sum == 5);
    }
    // our worker (1,1): 1 hp, carries 0, player 0, worker, no order
    for (const int p : {1, 5, 11, 17, 21}) CHECK(g.plane(p, 1, 1) == 1);
    // our base (2,1): 10 hp reads as >= 4, base
    for (const int p : {4, 5, 11, 15, 21}) CHECK(g.plane(p, 2, 1) == 1);
    // the enemy's base (1,2) and worker (2,2): player 1
    for (const int p : {4, 12, 15}) CHECK(g.plane(p, 1, 2) == 1);
    for (const int p : {1, 12, 17}) CHECK(g.plane(p, 2, 2) == 1);
    // a resource (0,0): 20 left reads as >= 4, no owner, resource
    for (const int p : {1, 9, 10, 14, 21}) CHECK(g.plane(p, 0, 0) == 1);
    // an empty cell (3,0)
    for (const int p : {0, 5, 10, 13, 21}) CHECK(g.plane(p, 3, 0) == 1);
    // a busy base shows its order; a loaded worker its load
    g.order(2, 1, HarvestAction::produce, up);
    CHECK(g.plane(21 + 4, 2, 1) == 1);
    CHECK(g.plane(21, 2, 1) == 0);
    g.order(1, 1, HarvestAction::move, up);
    g.order(1, 0, HarvestAction::harvest, left);
    CHECK(g.plane(6, 1, 0) == 1);
    CHECK(g.plane(5, 1, 0) == 0);
    CHECK(g.plane(21, 1, 0) == 1);  // the harvest finished within the step
}

TEST_CASE("harvest: the same orders give the same bits, whatever the reset seed") {
    for (const int size : {4, 10, 16, 24}) {
        CAPTURE(size);
        Game a(size, false), b(size, false);
        b.env.reset(12345, b.obs);
        maskrl::Rng rng(7);
        const auto nvec = a.env.action_space().nvec;
        std::array<int, 8> act{};
        for (int k = 0; k < 400; ++k) {
            for (std::size_t c = 0; c < 8; ++c)
                act[c] = static_cast<int>(rng.below(static_cast<std::uint64_t>(nvec[c])));
            // steer half the orders to our worker's cell, so that things happen
            if (k % 2 == 0) act[0] = a.cell(1, 1);
            const auto ra = a.env.step(act, a.obs), rb = b.env.step(act, b.obs);
            REQUIRE(std::memcmp(a.obs.data(), b.obs.data(), a.obs.size() * sizeof(float)) == 0);
            REQUIRE(ra.reward == rb.reward);
            REQUIRE(ra.truncated == rb.truncated);
            if (ra.truncated || ra.terminated) {
                a.env.reset(k, a.obs);
                b.env.reset(k + 1, b.obs);
            }
        }
    }
}

TEST_CASE("harvest: a step allocates nothing") {
    Game g(24, false);
    maskrl::Rng rng(3);
    const auto nvec = g.env.action_space().nvec;
    std::array<int, 8> act{};
    const long long before = allocations.load();
    for (int k = 0; k < 1000; ++k) {
        for (std::size_t c = 0; c < 8; ++c)
            act[c] = static_cast<int>(rng.below(static_cast<std::uint64_t>(nvec[c])));
        if (g.env.step(act, g.obs).truncated) g.env.reset(0, g.obs);
    }
    CHECK(allocations.load() == before);
}
