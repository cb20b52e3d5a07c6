#pragma once
/// \file
/// Data-parallel training over MPI: maskrl::MpiReducer, the Reducer (data_parallel.hpp) of the
/// processes of an MPI communicator. Optional: link the CMake target maskrl::mpi (Open MPI from
/// Debian: libopenmpi-dev, openmpi-bin); the rest of maskrl never includes this header.
///
/// Sums are added in rank order (rank 0 receives the other ranks' parts one after the other,
/// adds each, and broadcasts the total), so every rank gets the same bits and K ranks compute
/// what one process of K shards computes. That costs rank 0 (K - 1) receives per sum where a
/// ring allreduce would spread the traffic; docs/DISTRIBUTED.md gives the figures.

#include <mpi.h>

#include <algorithm>
#include <climits>
#include <cstddef>
#include <cstdlib>
#include <span>
#include <string>
#include <vector>

#include "maskrl/data_parallel.hpp"

namespace maskrl {

/// The Reducer of an MPI communicator's processes.
class MpiReducer final : public Reducer {
  public:
    /// Over `comm` (MPI must be initialised).
    explicit MpiReducer(MPI_Comm comm = MPI_COMM_WORLD) : comm_(comm) {
        check(MPI_Comm_rank(comm_, &rank_), "MPI_Comm_rank");
        check(MPI_Comm_size(comm_, &size_), "MPI_Comm_size");
    }

    int rank() const override { return rank_; }
    int size() const override { return size_; }
    void sum(std::span<float> values) override { ordered_sum(values, MPI_FLOAT); }
    void sum(std::span<double> values) override { ordered_sum(values, MPI_DOUBLE); }

    std::vector<std::vector<unsigned char>> all_gather(
        std::span<const unsigned char> bytes) override {
        if (bytes.size() > static_cast<std::size_t>(INT_MAX))
            throw DataParallelError("MpiReducer::all_gather: " + std::to_string(bytes.size()) +
                                    " bytes, more than one MPI message holds");
        const int mine = static_cast<int>(bytes.size());
        std::vector<int> counts(static_cast<std::size_t>(size_)), offsets(counts.size());
        check(MPI_Allgather(&mine, 1, MPI_INT, counts.data(), 1, MPI_INT, comm_),
              "MPI_Allgather");
        long long total = 0;
        for (std::size_t r = 0; r < counts.size(); ++r) {
            offsets[r] = static_cast<int>(total);
            total += counts[r];
            if (total > INT_MAX)
                throw DataParallelError("MpiReducer::all_gather: more than 2 GiB in all");
        }
        std::vector<unsigned char> all(static_cast<std::size_t>(std::max<long long>(total, 1)));
        check(MPI_Allgatherv(bytes.data(), mine, MPI_BYTE, all.data(), counts.data(),
                             offsets.data(), MPI_BYTE, comm_),
              "MPI_Allgatherv");
        std::vector<std::vector<unsigned char>> out(counts.size());
        for (std::size_t r = 0; r < counts.size(); ++r)
            out[r].assign(all.begin() + offsets[r], all.begin() + offsets[r] + counts[r]);
        return out;
    }

  private:
    template <class T>
    void ordered_sum(std::span<T> values, MPI_Datatype type) {
        if (size_ == 1) return;
        constexpr std::size_t chunk = std::size_t{1} << 24;  // elements per message
        for (std::size_t at = 0; at < values.size(); at += chunk) {
            const std::size_t n = std::min(chunk, values.size() - at);
            T* part = values.data() + at;
            const int count = static_cast<int>(n);
            if (rank_ == 0) {
                scratch_.resize(n * sizeof(T));
                T* incoming = reinterpret_cast<T*>(scratch_.data());
                for (int r = 1; r < size_; ++r) {
                    check(MPI_Recv(incoming, count, type, r, tag, comm_, MPI_STATUS_IGNORE),
                          "MPI_Recv from rank " + std::to_string(r));
                    for (std::size_t i = 0; i < n; ++i) part[i] += incoming[i];
                }
            } else {
                check(MPI_Send(part, count, type, 0, tag, comm_), "MPI_Send to rank 0");
            }
            check(MPI_Bcast(part, count, type, 0, comm_), "MPI_Bcast");
        }
    }

    static void check(int code, const std::string& what) {
        if (code == MPI_SUCCESS) return;
        char text[MPI_MAX_ERROR_STRING];
        int length = 0;
        MPI_Error_string(code, text, &length);
        throw DataParallelError(what + ": " + std::string(text, static_cast<std::size_t>(length)));
    }

    static constexpr int tag = 0x6d72;  // the sums' messages
    MPI_Comm comm_;
    int rank_ = 0, size_ = 1;
    std::vector<unsigned char> scratch_;  // rank 0: one rank's part of a sum (a T array)
};

/// Whether this process was started by an MPI launcher (mpirun, mpiexec, srun): the variables
/// Open MPI, MPICH and PMIx set in each process.
inline bool launched_by_mpi() {
    for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"})
        if (std::getenv(name) != nullptr) return true;
    return false;
}

/// MPI initialised for the lifetime of this object (threads may run beside the one that calls
/// MPI: MPI_THREAD_FUNNELED) and finalised at its end.
class MpiSession {
  public:
    MpiSession(int& argc, char**& argv) {
        int provided = 0;
        if (MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS)
            throw DataParallelError("MPI_Init_thread failed");
    }
    MpiSession(const MpiSession&) = delete;
    MpiSession& operator=(const MpiSession&) = delete;
    ~MpiSession() { MPI_Finalize(); }

    /// Ends every rank's process: the way out for a rank that failed while the others may wait
    /// in a collective call.
    [[noreturn]] static void abort_all(int code) {
        MPI_Abort(MPI_COMM_WORLD, code);
        std::abort();
    }
};

}  // namespace maskrl
