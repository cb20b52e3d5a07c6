#pragma once
// Command-line values that CLI11's own checks let through, shared by the example programs:
// CLI11 reads "-1" into an unsigned seed as 2^64 - 1, and CLI::Range passes NaN (every
// comparison with it is false), which then means "never" for a period or poisons a setting.

#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

namespace example_cli {

/// Seeds are whole numbers in 0 .. 2^64 - 1.
inline const CLI::Validator seed_value(
    [](std::string& text) -> std::string {
        std::uint64_t value = 0;
        const char* end = text.data() + text.size();
        const auto [ptr, ec] = std::from_chars(text.data(), end, value);
        if (text.empty() || text[0] == '-' || text[0] == '+' || ec != std::errc() || ptr != end)
            return "seed '" + text + "' is not a whole number in 0..18446744073709551615";
        return {};
    },
    "SEED");

inline std::string number_text(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", x);
    return buf;
}

/// Whether `text` is all of one finite number in [lowest, highest].
inline bool is_finite_in(const std::string& text, double lowest, double highest) {
    double value = 0;
    const char* end = text.data() + text.size();
    const auto [ptr, ec] = std::from_chars(text.data(), end, value);
    return !text.empty() && ec == std::errc() && ptr == end && std::isfinite(value) &&
           value >= lowest && value <= highest;
}

/// A finite number in [lowest, highest] (CLI11 names the option before the message).
inline CLI::Validator finite_in(double lowest, double highest) {
    const std::string range = "[" + number_text(lowest) + ", " + number_text(highest) + "]";
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            if (!is_finite_in(text, lowest, highest))
                return "'" + text + "' is not a finite number in " + range;
            return {};
        },
        "NUMBER in " + range);
}

/// Seconds between progress lines: a finite number in [0, 10^6].
inline const CLI::Validator progress_seconds_value(
    [](std::string& text) -> std::string {
        if (!is_finite_in(text, 0, 1e6))
            return "--progress '" + text + "' is not a number of seconds in [0, 1000000]";
        return {};
    },
    "SECONDS");

}  // namespace example_cli
