// maskrl-harvest: Huang and Ontanon's comparison of ways to handle invalid actions (masking,
// naive masking, a penalty, masking removed at evaluation) on the microRTS-style harvest task
// (maskrl/envs/harvest.hpp). The subcommands live in train.cpp and export.cpp; this wires them
// up and reports errors.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstring>
#include <exception>

#include "../common/cli_values.hpp"
#include "../common/stop_signals.hpp"
#include "export.hpp"
#include "train.hpp"

int main(int argc, char** argv) {
    // line by line into a log file too, so a run killed early still shows how it started
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    // SIGINT and SIGTERM: train stops after the iteration in progress (saying what its
    // checkpoint holds), export at once or once the files it is writing are in place
    example_signals::install("maskrl-harvest",
                             /*poll=*/argc >= 2 && std::strcmp(argv[1], "train") == 0);
    CLI::App app{"maskrl-harvest: invalid-action masking, naive masking, an invalid-action "
                 "penalty and masking removed, on the study's harvest maps"};
    app.require_subcommand(1);
    harvest_example::setup_train(app);
    harvest_example::setup_export(app);
    try {
        example_cli::check_command(app, argc, argv);
        app.parse(argc, argv);  // the subcommand runs in its callback
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    } catch (const example_signals::StoppedBySignal& e) {
        std::fprintf(stderr, "maskrl-harvest: %s\n", e.what());
        return 128 + e.signal;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "maskrl-harvest: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
