#pragma once
// maskrl-harvest's export subcommand.

#include <CLI/CLI.hpp>

namespace harvest_example {

/// Adds `export` (its options and the callback that runs it) to `app`.
void setup_export(CLI::App& app);

}  // namespace harvest_example
