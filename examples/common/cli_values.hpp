#pragma once
// Command-line values that CLI11's own checks let through, shared by the example programs:
// CLI11 reads "-1" into an unsigned seed as 2^64 - 1, and CLI::Range passes NaN (every
// comparison with it is false), which then means "never" for a period or poisons a setting.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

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

/// finite_in for a setting kept as a float: a value that float rounds to 0 (1e-50) is refused
/// too, rather than turned silently into none at all.
inline CLI::Validator finite_float_in(double lowest, double highest) {
    const CLI::Validator finite = finite_in(lowest, highest);
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            std::string message = finite(text);
            if (!message.empty()) return message;
            double value = 0;
            std::from_chars(text.data(), text.data() + text.size(), value);
            if (value != 0 && static_cast<float>(value) == 0)
                return "'" + text + "' rounds to 0 as a float; give 0 or a value of magnitude "
                                    "1e-38 or more";
            return {};
        },
        finite.get_description());
}

/// A whole number in [lowest, highest]; `why`, when given, follows the range in the message
/// (what the bound is for).
inline CLI::Validator whole_in(long long lowest, long long highest, std::string why = {}) {
    const std::string range = "[" + std::to_string(lowest) + ", " + std::to_string(highest) + "]";
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            long long value = 0;
            const char* end = text.data() + text.size();
            const auto [ptr, ec] = std::from_chars(text.data(), end, value);
            if (text.empty() || ec != std::errc() || ptr != end)
                return "'" + text + "' is not a whole number in " + range;
            if (value < lowest || value > highest)
                return "'" + text + "' is outside " + range + (why.empty() ? "" : ": " + why);
            return {};
        },
        "INTEGER in " + range);
}

/// One of `choices`, written as whole numbers ("4.0" is not 4).
inline CLI::Validator one_of(std::vector<int> choices) {
    std::string list;
    for (std::size_t i = 0; i < choices.size(); ++i)
        list += (i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ") + std::to_string(choices[i]);
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            int value = 0;
            const char* end = text.data() + text.size();
            const auto [ptr, ec] = std::from_chars(text.data(), end, value);
            const bool listed = std::find(choices.begin(), choices.end(), value) != choices.end();
            if (text.empty() || ec != std::errc() || ptr != end || !listed)
                return "'" + text + "' is not one of " + list;
            return {};
        },
        list);
}

/// A finite number in (0, highest], representable as a positive float.
inline CLI::Validator positive_up_to(double highest) {
    const std::string range = "(0, " + number_text(highest) + "]";
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            double value = 0;
            const char* end = text.data() + text.size();
            const auto [ptr, ec] = std::from_chars(text.data(), end, value);
            if (text.empty() || ec != std::errc() || ptr != end || !(value > 0) ||
                !(value <= highest))
                return "'" + text + "' is not a finite number in " + range;
            if (!(static_cast<float>(value) > 0))
                return "'" + text + "' rounds to 0 as a float; expected a number in " + range;
            return {};
        },
        "NUMBER in " + range);
}

/// Throws CLI::ExtrasError naming the command when argv[1] is neither an option nor one of
/// `app`'s subcommands (CLI11 would say only "A subcommand is required").
inline void check_command(CLI::App& app, int argc, char** argv) {
    if (argc < 2 || argv[1][0] == '-') return;
    const std::string word = argv[1];
    std::string names;
    for (const CLI::App* sub : app.get_subcommands({})) {
        if (sub->get_name() == word) return;
        names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    throw CLI::ExtrasError("unknown command '" + word + "'; expected one of " + names,
                           CLI::ExitCodes::ExtrasError);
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
