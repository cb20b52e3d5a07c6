// maskrl-nav: train, evaluate and draw the paper's robot-navigation agent. Each subcommand is
// one file under commands/; this only wires them up and reports errors.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "commands/commands.hpp"

int main(int argc, char** argv) {
    CLI::App app{"maskrl-nav: Maskable PPO for a differential-drive robot with 13 sonars and a "
                 "bumper (Tsampazis et al.), in maskrl's kinematic simulator"};
    app.require_subcommand(1);
    nav_example::setup_commands(app);
    try {
        app.parse(argc, argv);  // the chosen subcommand runs in its callback
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "maskrl-nav: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
