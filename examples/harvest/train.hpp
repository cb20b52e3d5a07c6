#pragma once
// maskrl-harvest train: the subcommand that trains one run (export.cpp is the other).

#include <CLI/CLI.hpp>

namespace harvest_example {

/// Adds `train` (its options and the callback that runs it) to `app`.
void setup_train(CLI::App& app);

}  // namespace harvest_example
