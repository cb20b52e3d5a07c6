// Mask<N>: set operations, and mask functions that compose.
#include <doctest/doctest.h>

#include "maskrl/mask.hpp"

using namespace maskrl;

namespace {
struct Probe {
    int free_actions = 0b0111;
};
}  // namespace

TEST_CASE("mask: set operations") {
    using M = Mask<5>;
    CHECK(M().count() == 5);
    CHECK(M::none().count() == 0);
    const M a = M::only({0, 2}), b = M::only({2, 3});
    CHECK((a & b) == M::only({2}));
    CHECK((a | b) == M::only({0, 2, 3}));
    CHECK(~a == M::only({1, 3, 4}));
    M c = M::all();
    c.forbid(4);
    CHECK(!c.allowed(4));
    CHECK(c.count() == 4);
    CHECK(Mask<64>().count() == 64);
}

TEST_CASE("mask functions compose: and, or, override") {
    auto task = [](const Probe& p) { return Mask<4>::from_bits(p.free_actions); };
    auto safety = [](const Probe&) { return Mask<4>::only({1, 2, 3}); };
    auto emergency = [](const Probe&) {
        MaskDecision<4> d;
        d.allow(0);   // always allow action 0
        d.forbid(2);  // never action 2
        return d;
    };
    const Probe p;
    CHECK(mask_and(task, safety)(p) == Mask<4>::only({1, 2}));
    CHECK(mask_or(task, safety)(p) == Mask<4>::only({0, 1, 2, 3}));
    CHECK(mask_override(mask_and(task, safety), emergency)(p) == Mask<4>::only({0, 1}));
}

TEST_CASE("mask: an action outside the mask's range is refused, naming it") {
    CHECK_THROWS_WITH_AS(Mask<4>::only({4}), "maskrl::Mask<4>: action 4 is outside [0, 4)",
                         std::out_of_range);
    Mask<4> m;
    volatile int beyond = 64, first_out = 4;  // run-time values, as a user's would be
    CHECK_THROWS_AS(m.forbid(-1), std::out_of_range);
    CHECK_THROWS_AS(m.allow(beyond), std::out_of_range);
    CHECK_THROWS_AS((void)m.allowed(first_out), std::out_of_range);
    static_assert(Mask<4>::only({0, 3}).count() == 2);  // still usable at compile time
}
