#pragma once
// maskrl-nav under MPI: the ranks of `mpirun -np K maskrl-nav train ...` (main.cpp sets them
// up where maskrl-nav was built with MPI), and a fault that tests inject into one rank.

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <maskrl/data_parallel.hpp>
#include <stdexcept>
#include <string>

namespace nav_example {

/// The ranks this process trains with (null: alone, or one rank).
inline maskrl::Reducer*& parallel_ranks() {
    static maskrl::Reducer* reducer = nullptr;
    return reducer;
}

/// Whether this process writes the run's files and prints (rank 0, or alone).
inline bool is_root(const maskrl::Reducer* reducer) { return !reducer || reducer->rank() == 0; }

/// MASKRL_NAV_FAULT=RANK:UPDATE[:kill] makes rank RANK throw (or die by SIGKILL) after its
/// update UPDATE: how tests/mpi/nav-mpi.sh checks that a failed rank ends the whole run with
/// its checkpoint intact. Unset, it does nothing.
inline void inject_fault(int rank, long long update) {
    const char* spec = std::getenv("MASKRL_NAV_FAULT");
    if (spec == nullptr) return;
    int fault_rank = -1;
    long long fault_update = -1;
    char kind[8] = "";
    if (std::sscanf(spec, "%d:%lld:%7s", &fault_rank, &fault_update, kind) < 2) return;
    if (fault_rank != rank || fault_update != update) return;
    if (std::string(kind) == "kill") std::raise(SIGKILL);
    throw std::runtime_error("fault injected by MASKRL_NAV_FAULT after update " +
                             std::to_string(update));
}

}  // namespace nav_example
