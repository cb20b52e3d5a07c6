#pragma once
/// \file
/// A fork-join team of threads for the matrix products and optimiser steps of one training
/// process: the caller and `size() - 1` persistent workers split a job of fixed chunks.
///
/// Work is described as chunks whose boundaries depend only on the problem's shape, never on
/// the number of threads, and each chunk is computed the same way whoever runs it; so a team of
/// any size gives bit-identical results. Each thread starts on a share of its own, and one done
/// with it takes the chunks left in the others', the caller included, so a job never waits for
/// a worker the system has not scheduled (on a busy machine, a fixed share per thread made 2
/// threads slower than 1 many times over). Waiting threads poll briefly (the next job of a
/// training loop usually follows within microseconds; 100 µs at most, and not at all when the
/// team has more threads than the machine has cores or while the cores are contended, below),
/// then sleep on a futex: the workers until the next job, the caller until its last chunk is
/// done.
///
/// Stealing cannot help with a worker preempted in the middle of a chunk (the caller waits for
/// it), nor with workers that seldom get a core but take it from the caller when they do.
/// Where other processes keep the cores busy, that made 2 threads slower than 1; so the
/// caller times its jobs, and a detail::TeamGate (detail/team_gate.hpp) runs the next jobs on
/// the caller alone while the team is slower per chunk than the caller alone, trying the team
/// again after stretches that grow while it keeps losing. And a thread that polls and finds
/// itself preempted in between (a gap in its polling) makes every thread of the team sleep
/// instead of polling for the next 200 ms: on a busy machine, polling only takes a core from
/// a thread with work.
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
#include <cstdint>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "maskrl/detail/float_mode.hpp"
#include "maskrl/detail/team_gate.hpp"

namespace maskrl {

namespace detail {
/// Calls `f(c)` for every chunk c in [0, chunks) on this thread, each even when an earlier one
/// raised; returns the first (the lowest chunk's) exception, or none.
template <class F>
std::exception_ptr run_each_chunk(int chunks, F& f) {
    std::exception_ptr error;
    for (int c = 0; c < chunks; ++c) {
        try {
            f(c);
        } catch (...) {
            if (!error) error = std::current_exception();
        }
    }
    return error;
}
}  // namespace detail

/// Threads that run `parallel_for` jobs together with the calling thread.
class ThreadTeam {
public:
    /// A team of `threads` threads in all (the caller counts as one); 1 runs everything inline.
    explicit ThreadTeam(int threads = 1) : gate_(std::max(threads, 2)) {
        if (threads < 1 || threads > 256)
            throw std::invalid_argument("ThreadTeam: threads = " + std::to_string(threads) +
                                        " is out of range: expected 1..256");
        size_ = threads;
        if (threads > 1) Eigen::setNbThreads(1);
        // more threads than cores: a spinning thread only keeps a working one off its core
        const unsigned cores = std::thread::hardware_concurrency();
        spin_time_ = cores != 0 && static_cast<unsigned>(threads) > cores
                         ? std::chrono::microseconds(0)
                         : max_spin_time;
        tickets_ = std::vector<Ticket>(static_cast<std::size_t>(threads));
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

    /// Jobs of more than one chunk that the caller ran alone because the team was losing time
    /// on this machine (see detail::TeamGate); read it on the thread that calls parallel_for.
    long long jobs_alone() const { return jobs_alone_; }

    /// Calls `f(c)` once for every chunk c in [0, chunks). Thread t (the caller is 0) starts on
    /// its own share, the contiguous range [chunks * t / size, chunks * (t + 1) / size), so
    /// that it reads the same weights job after job; a thread done with its share takes the
    /// chunks still left in the others', so a job never waits for a worker the system has not
    /// scheduled yet. While the team loses time on this machine, the caller runs the chunks
    /// alone (see detail::TeamGate); results are the same either way. Returns when all calls
    /// are done: every chunk runs even when another raised, and the exception rethrown is that
    /// of the lowest chunk that raised one, so which error a job reports does not depend on the
    /// team's size or on which thread ran first. One caller at a time: a call from a second
    /// thread, or from inside `f`, while a job runs throws std::logic_error.
    template <class F>
    void parallel_for(int chunks, F&& f) {
        if (size_ == 1 || chunks <= 1) {
            if (const std::exception_ptr error = detail::run_each_chunk(chunks, f))
                std::rethrow_exception(error);
            return;
        }
        if (busy_.exchange(true, std::memory_order_acquire))
            throw std::logic_error("ThreadTeam::parallel_for: the team is already running a job "
                                   "(called from a second thread, or from inside a job)");
        struct Release {
            std::atomic<bool>& busy;
            ~Release() { busy.store(false, std::memory_order_release); }
        } release{busy_};
        // the gate's state is the caller's alone: `busy_` orders one caller after the last
        if (!gate_.next_on_team()) {
            ++jobs_alone_;
            // alone, without the tickets: a worker still in the loop of an earlier job finds
            // none to claim, so none can hold this job up
            const double since = seconds_since_mark(true);
            const std::exception_ptr error = detail::run_each_chunk(chunks, f);
            gate_.record_alone(since + seconds_since_mark(false), chunks);
            if (error) std::rethrow_exception(error);
            return;
        }
        using Job = std::remove_reference_t<F>;
        job_ = const_cast<void*>(static_cast<const void*>(&f));
        invoke_ = [](void* job, int c) { (*static_cast<Job*>(job))(c); };
        using Clock = std::chrono::steady_clock;
        const double since = seconds_since_mark(true);
        mode_ = float_mode();
        error_ = nullptr;
        error_chunk_ = chunks;
        chunks_ = chunks;
        done_.store(0, std::memory_order_relaxed);
        // publishing the tickets publishes the job: a chunk is claimed from one before the
        // job's fields are read
        for (int t = 0; t < size_; ++t)
            tickets_[static_cast<std::size_t>(t)].next_and_end.store(
                ticket(chunks * t / size_, chunks * (t + 1) / size_), std::memory_order_release);
        generation_.fetch_add(1, std::memory_order_release);
        generation_.notify_all();
        const int own_chunks = run_chunks_claimed(0);
        const auto own_done = Clock::now();
        // the chunks other threads took: poll briefly, then sleep until the last one is done
        Poll poll(*this, own_done);
        for (unsigned polls = 1;; ++polls) {
            const int done = done_.load(std::memory_order_acquire);
            if (done == chunks) break;
            if (polls % 64 == 0 && !poll.again()) done_.wait(done, std::memory_order_acquire);
        }
        gate_.record_team(since + seconds_since_mark(false), own_chunks, chunks);
        if (error_) std::rethrow_exception(error_);
    }

private:
    // How long a waiting thread polls before it sleeps: longer than the serial stretches of a
    // training loop between two products (tens of microseconds), so that the workers are
    // awake when the next job comes, without a futex wake-up. None when the team has more
    // threads than the machine has cores.
    static constexpr std::chrono::microseconds max_spin_time{100};

    // A thread that polls and finds, between two of its looks at the clock, a gap no loop of
    // polls takes was off its core: another thread wanted it. Polling then only takes the cores
    // from threads with work (on 2 cores beside two busy processes, the workers' polling
    // between jobs slowed the caller's own work between them, which no job's timing shows, so
    // the gate saw a team that won while 2 threads were 10 % slower than 1). So for a while
    // after such a gap, every thread of the team sleeps at once instead of polling.
    static constexpr std::chrono::microseconds preempted_gap{250};
    static constexpr std::chrono::milliseconds contended_pause{200};

    // One thread's polling: whether it goes on, checked every few dozen polls.
    class Poll {
    public:
        Poll(ThreadTeam& team, std::chrono::steady_clock::time_point start)
            : team_(team), start_(start), last_(start) {}
        bool again() {
            const auto now = std::chrono::steady_clock::now();
            const auto ticks = now.time_since_epoch().count();
            if (now - last_ > preempted_gap)
                team_.contended_until_.store(
                    ticks + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                contended_pause)
                                .count(),
                    std::memory_order_relaxed);
            last_ = now;
            return now - start_ <= team_.spin_time_ &&
                   ticks >= team_.contended_until_.load(std::memory_order_relaxed);
        }

    private:
        ThreadTeam& team_;
        std::chrono::steady_clock::time_point start_, last_;
    };

    // Seconds since the caller's last mark, and now the mark: taken where a job starts (the
    // time between two jobs counts only up to `max_gap`: a pause in the program says nothing
    // of the team) and where it ends (the job's own time counts whole).
    static constexpr std::chrono::milliseconds max_gap{5};
    double seconds_since_mark(bool job_start) {
        const auto now = std::chrono::steady_clock::now();
        const auto since = now - mark_;
        mark_ = now;
        return job_start && since > max_gap ? 0.0 : std::chrono::duration<double>(since).count();
    }

    // A share's ticket: its next chunk to claim (high half) and its end (low half); a cache
    // line each, so that claims in one share do not slow down another's.
    struct alignas(64) Ticket {
        std::atomic<std::uint64_t> next_and_end{0};
    };
    static std::uint64_t ticket(int next, int end) {
        return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(next)) << 32) |
               static_cast<std::uint32_t>(end);
    }

    // Claims and runs chunks until none is left: thread t's own share first, then the others'.
    // A claim succeeds only while its share has unclaimed chunks, and the caller waits for
    // every claimed chunk, so the job's fields stay valid for as long as they are read here.
    // Returns how many chunks it ran.
    int run_chunks_claimed(int t) {
        int ran = 0;
        for (int k = 0; k < size_; ++k) {
            std::atomic<std::uint64_t>& share =
                tickets_[static_cast<std::size_t>((t + k) % size_)].next_and_end;
            std::uint64_t now = share.load(std::memory_order_acquire);
            for (;;) {
                const auto next = static_cast<int>(now >> 32);
                const auto end = static_cast<int>(now & 0xffffffffu);
                if (next >= end) break;
                if (!share.compare_exchange_weak(now, ticket(next + 1, end),
                                                 std::memory_order_acq_rel,
                                                 std::memory_order_acquire))
                    continue;  // `now` holds the ticket as it is now
                // the job's size, read while the job is surely running: once this chunk counts
                // as done, the caller may return and the next job rewrite chunks_
                const int total = chunks_;
                if (float_mode() != mode_) set_float_mode(mode_);
                try {
                    invoke_(job_, next);
                } catch (...) {
                    std::lock_guard lock(error_mutex_);
                    if (next < error_chunk_) {  // the lowest chunk's, whichever thread ran first
                        error_ = std::current_exception();
                        error_chunk_ = next;
                    }
                }
                if (done_.fetch_add(1, std::memory_order_acq_rel) + 1 == total) done_.notify_one();
                ++ran;
                now = share.load(std::memory_order_acquire);
            }
        }
        return ran;
    }

    void stop_workers() {
        stopping_.store(true, std::memory_order_relaxed);
        generation_.fetch_add(1, std::memory_order_release);
        generation_.notify_all();
        for (auto& w : workers_) w.join();
        workers_.clear();
    }

    void work(int t) {
        unsigned long long seen = 0;
        for (;;) {
            unsigned long long now = generation_.load(std::memory_order_acquire);
            Poll poll(*this, std::chrono::steady_clock::now());
            for (unsigned polls = 1; now == seen; ++polls) {
                if (polls % 64 == 0 && !poll.again()) break;
                now = generation_.load(std::memory_order_acquire);
            }
            if (now == seen) {
                generation_.wait(seen, std::memory_order_acquire);
                continue;
            }
            seen = now;
            if (stopping_.load(std::memory_order_relaxed)) return;
            run_chunks_claimed(t);
        }
    }

    int size_ = 1;
    std::chrono::microseconds spin_time_ = max_spin_time;
    std::vector<std::thread> workers_;
    std::atomic<unsigned long long> generation_{0};  // one more per job: wakes the workers
    std::vector<Ticket> tickets_;                    // one per thread's share of the job
    std::atomic<int> done_{0};                       // chunks of the job finished
    std::atomic<bool> stopping_{false};
    // until when (steady_clock ticks) the team's threads sleep instead of polling; see Poll
    std::atomic<std::chrono::steady_clock::rep> contended_until_{0};
    std::atomic<bool> busy_{false};  // a job is running
    void* job_ = nullptr;
    void (*invoke_)(void*, int) = nullptr;
    int chunks_ = 0;     // the job's chunk count
    unsigned mode_ = 0;  // the caller's floating-point mode for this job
    std::mutex error_mutex_;
    std::exception_ptr error_;
    int error_chunk_ = 0;  ///< the chunk error_ came from (guarded by error_mutex_)
    std::chrono::steady_clock::time_point mark_{};  // the caller's last job start or end
    detail::TeamGate gate_;     // whether the next job wakes the workers; the caller's alone
    long long jobs_alone_ = 0;  // the caller's alone too
};

/// Runs `f(c)` for every chunk c in [0, chunks): on `team` when there is one, else inline; as
/// parallel_for, every chunk runs and the lowest chunk's exception is rethrown.
template <class F>
void run_chunks(ThreadTeam* team, int chunks, F&& f) {
    if (team) {
        team->parallel_for(chunks, f);
        return;
    }
    if (const std::exception_ptr error = detail::run_each_chunk(chunks, f))
        std::rethrow_exception(error);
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
