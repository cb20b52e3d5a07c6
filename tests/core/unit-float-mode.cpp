// FlushDenormals and the team's workers computing under the caller's floating-point mode.
#include <doctest/doctest.h>

#include <limits>
#include <vector>

#include "maskrl/detail/float_mode.hpp"
#include "maskrl/thread_team.hpp"

using namespace maskrl;

#if MASKRL_HAS_MXCSR
TEST_CASE("FlushDenormals: denormal results become zero inside the scope, not after") {
    volatile float tiny = std::numeric_limits<float>::min();  // smallest normal float
    volatile float half = 0.5f;
    const unsigned before = float_mode();
    {
        const FlushDenormals flush;
        CHECK(tiny * half == 0.0f);
        // the team's workers compute under the caller's mode
        ThreadTeam team(2);
        std::vector<float> out(2, 1.0f);
        team.parallel_for(2, [&](int c) { out[static_cast<std::size_t>(c)] = tiny * half; });
        CHECK(out[0] == 0.0f);
        CHECK(out[1] == 0.0f);
    }
    CHECK(float_mode() == before);
    CHECK(tiny * half > 0.0f);
    {
        const FlushDenormals off(false);
        CHECK(tiny * half > 0.0f);
    }
}
#endif
