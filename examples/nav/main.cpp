// maskrl-nav: train, evaluate and draw the paper's robot-navigation agent. Each subcommand is
// one file under commands/; this only wires them up and reports errors. Built with MPI and
// started by mpirun, `train` trains one agent with every rank (parallel.hpp).

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstring>
#include <exception>
#include <optional>

#include "../common/cli_values.hpp"
#include "commands/commands.hpp"
#include "files.hpp"
#include "parallel.hpp"
#ifdef MASKRL_WITH_MPI
#include <maskrl/mpi.hpp>
#endif

int main(int argc, char** argv) {
#ifdef MASKRL_WITH_MPI
    std::optional<maskrl::MpiSession> mpi;
    std::optional<maskrl::MpiReducer> ranks;
    if (maskrl::launched_by_mpi()) {
        mpi.emplace(argc, argv);
        ranks.emplace();
        if (ranks->size() > 1) {
            if (argc < 2 || std::strcmp(argv[1], "train") != 0) {
                if (ranks->rank() == 0)
                    std::fprintf(stderr, "maskrl-nav: error: only train runs on several MPI "
                                         "ranks (start the others without mpirun)\n");
                return 2;
            }
            nav_example::parallel_ranks() = &*ranks;
        }
    }
#endif
    // SIGINT and SIGTERM: train stops after the iteration in progress, the others at once or
    // once the outputs they are writing are in place (files.hpp); under mpirun, where each
    // rank would stop at a different iteration, they keep their default
    if (!nav_example::parallel_ranks())
        nav_example::signals::install("maskrl-nav",
                                      /*poll=*/argc >= 2 && std::strcmp(argv[1], "train") == 0);
    CLI::App app{"maskrl-nav: Maskable PPO for a differential-drive robot with 13 sonars and a "
                 "bumper (Tsampazis et al.), in maskrl's kinematic simulator"};
    app.require_subcommand(1);
    nav_example::setup_commands(app);
    try {
        example_cli::check_command(app, argc, argv);
        app.parse(argc, argv);  // the chosen subcommand runs in its callback
    } catch (const CLI::ParseError& e) {
        return app.exit(e);  // every rank parses the same line: all of them end here
    } catch (const nav_example::StoppedBySignal& e) {
        std::fprintf(stderr, "maskrl-nav: %s\n", e.what());
        return 128 + e.signal;
    } catch (const std::exception& e) {
        if (const maskrl::Reducer* r = nav_example::parallel_ranks()) {
            // the other ranks may wait in a collective call: end them all
            std::fprintf(stderr, "maskrl-nav: error on rank %d of %d: %s\n", r->rank(), r->size(),
                         e.what());
#ifdef MASKRL_WITH_MPI
            maskrl::MpiSession::abort_all(1);
#endif
        }
        std::fprintf(stderr, "maskrl-nav: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
