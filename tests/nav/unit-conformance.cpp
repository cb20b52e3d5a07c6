// Conformance with the authors' own code: every row of the recorded cases of their advanced
// mask and their step reward (tests/nav/data/README.md says what the tables hold) must come
// out the same here.
//
// The files are read from the paths in the environment variables MASKRL_MASK_CASES and
// MASKRL_REWARD_CASES when set, else from the copies in tests/nav/data. Columns are found by
// name.

#include <doctest/doctest.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "conformance_cases.hpp"
#include "maskrl/envs/nav/masks.hpp"
#include "maskrl/envs/nav/reward.hpp"

namespace {

namespace nav = maskrl::envs::nav;
using namespace maskrl::testing::conformance;

// "allow F B L R N = 1 0 1 1 1, flags L R = 0 1".
std::string describe(maskrl::Mask<nav::action_count> mask, nav::LatchFlags flags) {
    std::ostringstream out;
    out << "allow F B L R N =";
    for (int a = 0; a < nav::action_count; ++a) out << ' ' << (mask.allowed(a) ? 1 : 0);
    out << ", flags L R = " << flags.left << ' ' << flags.right;
    return out.str();
}

void check_mask_cases(const std::string& path) {
    const std::vector<MaskCase> cases = read_mask_cases(path);
    std::size_t matching = 0;
    for (const MaskCase& c : cases) {
        nav::LatchFlags flags = c.flags_before;
        const maskrl::Mask<nav::action_count> got = nav::advanced_mask(c.inputs, flags);
        if (got == c.expected && flags == c.flags_after) {
            ++matching;
        } else {
            const std::string message = path + " line " + std::to_string(c.line) +
                                        ": expected " + describe(c.expected, c.flags_after) +
                                        ", got " + describe(got, flags);
            FAIL_CHECK(message);
        }
    }
    MESSAGE(path << ": " << matching << " of " << cases.size() << " rows match");
    CHECK(matching == cases.size());
}

void check_reward_cases(const std::string& path) {
    const CsvTable table = read_csv(path);
    const std::size_t distance = column(table, "distance");
    const std::size_t initial_distance = column(table, "initial_distance");
    const std::size_t min_distance_before = column(table, "min_distance_before");
    const std::size_t angle = column(table, "angle");
    const std::size_t previous_angle = column(table, "previous_angle");
    std::size_t ds[nav::sonar_count];
    for (int i = 0; i < nav::sonar_count; ++i) ds[i] = column(table, "ds" + std::to_string(i));
    const std::size_t touch_l = column(table, "touch_l"), touch_r = column(table, "touch_r");
    const std::size_t step = column(table, "step"), step_limit = column(table, "step_limit");
    const std::size_t w_distance = column(table, "w_distance");
    const std::size_t w_angle = column(table, "w_angle");
    const std::size_t w_sensors = column(table, "w_sensors");
    const std::size_t w_reach = column(table, "w_reach");
    const std::size_t w_collision = column(table, "w_collision");
    const std::size_t reward = column(table, "reward");
    const std::size_t min_distance_after = column(table, "min_distance_after");
    const std::size_t reached = column(table, "reached");

    std::size_t matching = 0;
    for (std::size_t row = 0; row < table.rows.size(); ++row) {
        nav::RewardInputs in;
        in.distance = number<double>(table, row, distance);
        in.initial_distance = number<double>(table, row, initial_distance);
        in.angle = number<double>(table, row, angle);
        in.previous_angle = number<double>(table, row, previous_angle);
        for (int i = 0; i < nav::sonar_count; ++i)
            in.readings[i] = number<float>(table, row, ds[i]);
        in.touch_left = flag(table, row, touch_l);
        in.touch_right = flag(table, row, touch_r);
        in.step = number<long long>(table, row, step);
        in.step_limit = number<long long>(table, row, step_limit);
        const nav::RewardWeights weights{.distance = number<double>(table, row, w_distance),
                                         .angle = number<double>(table, row, w_angle),
                                         .sensors = number<double>(table, row, w_sensors),
                                         .reach = number<double>(table, row, w_reach),
                                         .collision = number<double>(table, row, w_collision)};
        const double expected_reward = number<double>(table, row, reward);
        const double expected_min = number<double>(table, row, min_distance_after);
        const bool expected_reached = flag(table, row, reached);

        const nav::RewardResult got =
            nav::step_reward(in, number<double>(table, row, min_distance_before), weights);
        // The reward is printed with 10 significant digits and |reward| stays near or below
        // 1000, so the printed value is within 5e-7 of the true one: 1e-6 absolute, growing
        // relatively (1e-9) only for larger values. The minimum is copied from an input printed
        // at ~1e-9 precision, so 1e-12 separates "the same value" from any other.
        const double reward_tolerance = 1e-6 * std::max(1.0, std::abs(expected_reward) / 1000.0);
        const bool reward_ok = std::abs(got.reward - expected_reward) <= reward_tolerance;
        const bool min_ok = std::abs(got.min_distance_after - expected_min) <= 1e-12;
        const bool reached_ok = got.reached == expected_reached;
        if (reward_ok && min_ok && reached_ok) {
            ++matching;
        } else {
            std::ostringstream message;
            message << std::setprecision(12) << path << " line " << table.line_numbers[row]
                    << ": expected reward " << expected_reward << ", min_distance_after "
                    << expected_min << ", reached " << expected_reached << "; got reward "
                    << got.reward << ", min_distance_after " << got.min_distance_after
                    << ", reached " << got.reached;
            FAIL_CHECK(message.str());
        }
    }
    MESSAGE(path << ": " << matching << " of " << table.rows.size() << " rows match");
    CHECK(matching == table.rows.size());
}

// Runs one file's check; a file that cannot be read fails the test without stopping the others.
template <class Check>
void check_file(const std::string& path, Check check) {
    try {
        check(path);
    } catch (const CsvError& error) {
        FAIL_CHECK(std::string(error.what()));
    }
}

}  // namespace

TEST_CASE("conformance") {
    check_file(case_file("MASKRL_MASK_CASES", "advanced-mask.csv"), check_mask_cases);
    check_file(case_file("MASKRL_REWARD_CASES", "reward.csv"), check_reward_cases);
}
