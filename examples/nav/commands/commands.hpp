#pragma once
// maskrl-nav's subcommands. Each lives in commands/<name>.cpp, which defines
// `void setup_<name>(CLI::App&)`: it adds the subcommand, its options and a callback that runs
// it. Adding a subcommand is that one file and its name in this list.

#include <CLI/CLI.hpp>

#define MASKRL_NAV_COMMANDS(X) X(train) X(eval) X(render) X(export) X(search)

namespace nav_example {

#define MASKRL_NAV_DECLARE(name) void setup_##name(CLI::App& app);
MASKRL_NAV_COMMANDS(MASKRL_NAV_DECLARE)
#undef MASKRL_NAV_DECLARE

/// Adds every subcommand to `app`, in the order of the list.
inline void setup_commands(CLI::App& app) {
#define MASKRL_NAV_SETUP(name) setup_##name(app);
    MASKRL_NAV_COMMANDS(MASKRL_NAV_SETUP)
#undef MASKRL_NAV_SETUP
}

}  // namespace nav_example
