#pragma once
/// \file
/// A fork-join team of threads for the matrix products and optimiser steps of one training
/// process: the caller and `size() - 1` persistent workers split a job of fixed chunks.
///
/// Work is described as chunks whose boundaries depend only on the problem's shape, never on
/// the number of threads, and each chunk is computed the same way whoever runs it; so a team of
/// any size gives bit-identical results. Workers spin briefly after a job (the next job of a
/// training loop usually follows within microseconds, 200 µs at most), then sleep on a futex.
///
/// Workers compute under the caller's floating-point mode (see detail/float_mode.hpp), so a job
/// gives the same bits whichever thread runs a chunk.
///
/// A team of more than one thread sets Eigen's own threading to one thread
/// (`Eigen::setNbThreads(1)`): with OpenMP, Eigen would otherwise start a parallel region
/// inside every worker and oversubscribe the cores many times over.

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "maskrl/detail/float_mode.hpp"

namespace maskrl {

/// Threads that run `parallel_for` jobs together with the calling thread.
class ThreadTeam {
public:
    /// A team of `threads` threads in all (the caller counts as one); 1 runs everything inline.
    explicit ThreadTeam(int threads = 1) {
        if (threads < 1 || threads > 256)
            throw std::invalid_argument("ThreadTeam: threads = " + std::to_string(threads) +
                                        " is out of range: expected 1..256");
        size_ = threads;
        if (threads > 1) Eigen::setNbThreads(1);
        workers_.reserve(static_cast<std::size_t>(threads - 1));
        try {
            for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { work(t); });
        } catch (...) {  // a thread failed to start: stop the ones that did, then report it
            stop_workers();
            throw;
        }
    }
    ThreadTeam(const ThreadTeam&) = delete;
    ThreadTeam& operator=(const ThreadTeam&) = delete;
    ~ThreadTeam() { stop_workers(); }

    /// Number of threads, the caller included.
    int size() const { return size_; }

    /// Calls `f(c)` for every chunk c in [0, chunks): thread t runs the contiguous range
    /// [chunks * t / size, chunks * (t + 1) / size). Returns when all calls are done and
    /// rethrows the first exception one of them raised. One caller at a time: a call from a
    /// second thread, or from inside `f`, while a job runs throws std::logic_error.
    template <class F>
    void parallel_for(int chunks, F&& f) {
        if (size_ == 1 || chunks <= 1) {
            for (int c = 0; c < chunks; ++c) f(c);
            return;
        }
        if (busy_.exchange(true, std::memory_order_acquire))
            throw std::logic_error("ThreadTeam::parallel_for: the team is already running a job "
                                   "(called from a second thread, or from inside a job)");
        struct Release {
            std::atomic<bool>& busy;
            ~Release() { busy.store(false, std::memory_order_release); }
        } release{busy_};
        using Job = std::remove_reference_t<F>;
        job_ = const_cast<void*>(static_cast<const void*>(&f));
        invoke_ = [](void* job, int c) { (*static_cast<Job*>(job))(c); };
        chunks_ = chunks;
        mode_ = float_mode();
        error_ = nullptr;
        pending_.store(size_ - 1, std::memory_order_relaxed);
        generation_.fetch_add(1, std::memory_order_release);
        generation_.notify_all();
        run_share(0);
        const auto start = std::chrono::steady_clock::now();
        for (unsigned polls = 1; pending_.load(std::memory_order_acquire) != 0; ++polls)
            if (polls % 128 == 0 && std::chrono::steady_clock::now() - start > spin_time)
                std::this_thread::yield();
        if (error_) std::rethrow_exception(error_);
    }

private:
    // How long a waiting thread polls before it gives up its core: longer than the serial
    // stretches of a training loop between two products (tens of microseconds), so the
    // workers are awake when the next job comes, without a futex wake-up.
    static constexpr std::chrono::microseconds spin_time{200};

    void stop_workers() {
        stopping_.store(true, std::memory_order_relaxed);
        generation_.fetch_add(1, std::memory_order_release);
        generation_.notify_all();
        for (auto& w : workers_) w.join();
        workers_.clear();
    }

    void run_share(int t) {
        const int begin = chunks_ * t / size_, end = chunks_ * (t + 1) / size_;
        try {
            for (int c = begin; c < end; ++c) invoke_(job_, c);
        } catch (...) {
            std::lock_guard lock(error_mutex_);
            if (!error_) error_ = std::current_exception();
        }
    }

    void work(int t) {
        unsigned long long seen = 0;
        for (;;) {
            unsigned long long now = generation_.load(std::memory_order_acquire);
            const auto start = std::chrono::steady_clock::now();
            for (unsigned polls = 1; now == seen; ++polls) {
                if (polls % 128 == 0 && std::chrono::steady_clock::now() - start > spin_time)
                    break;
                now = generation_.load(std::memory_order_acquire);
            }
            if (now == seen) {
                generation_.wait(seen, std::memory_order_acquire);
                continue;
            }
            seen = now;
            if (stopping_.load(std::memory_order_relaxed)) return;
            if (float_mode() != mode_) set_float_mode(mode_);
            run_share(t);
            pending_.fetch_sub(1, std::memory_order_acq_rel);
        }
    }

    int size_ = 1;
    std::vector<std::thread> workers_;
    std::atomic<unsigned long long> generation_{0};
    std::atomic<int> pending_{0};
    std::atomic<bool> stopping_{false};
    std::atomic<bool> busy_{false};  // a job is running
    void* job_ = nullptr;
    void (*invoke_)(void*, int) = nullptr;
    int chunks_ = 0;
    unsigned mode_ = 0;  // the caller's floating-point mode for this job
    std::mutex error_mutex_;
    std::exception_ptr error_;
};

/// Runs `f(c)` for every chunk c in [0, chunks): on `team` when there is one, else inline.
template <class F>
void run_chunks(ThreadTeam* team, int chunks, F&& f) {
    if (team)
        team->parallel_for(chunks, f);
    else
        for (int c = 0; c < chunks; ++c) f(c);
}

/// Chunk count for splitting `work` multiply-adds into pieces of at least `min_chunk_work`,
/// at most `max_chunks`, a power of two (so a team of 2 or 4 threads gets equal shares). It
/// depends on the shape only, never on the team.
inline int chunk_count(double work, double min_chunk_work = 1 << 20, int max_chunks = 8) {
    int chunks = 1;
    while (chunks < max_chunks && work >= 2.0 * chunks * min_chunk_work) chunks *= 2;
    return chunks;
}

}  // namespace maskrl
