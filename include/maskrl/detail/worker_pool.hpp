#pragma once
/// \file
/// A minimal persistent thread pool for stepping environment copies in parallel.

#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace maskrl::detail {

/// Runs `f(i)` for i in [0, n) on `threads` threads (the caller is one of them). Work is split
/// into fixed contiguous chunks, so which thread runs which index never depends on timing.
class WorkerPool {
public:
    explicit WorkerPool(int threads) {
        for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { work(t); });
        thread_count_ = threads < 1 ? 1 : threads;
    }
    WorkerPool(const WorkerPool&) = delete;
    WorkerPool& operator=(const WorkerPool&) = delete;
    ~WorkerPool() {
        {
            std::lock_guard lock(mutex_);
            stopping_ = true;
            ++generation_;
        }
        wake_.notify_all();
        for (auto& w : workers_) w.join();
    }

    /// Number of threads, including the caller.
    int thread_count() const { return thread_count_; }

    /// Calls `f(i)` for every i in [0, n); rethrows the first exception a call raised.
    template <class F>
    void run(int n, F& f) {
        if (thread_count_ == 1 || n <= 1) {
            for (int i = 0; i < n; ++i) f(i);
            return;
        }
        {
            std::lock_guard lock(mutex_);
            job_ = &f;
            invoke_ = [](void* job, int i) { (*static_cast<F*>(job))(i); };
            count_ = n;
            pending_ = static_cast<int>(workers_.size());
            error_ = nullptr;
            ++generation_;
        }
        wake_.notify_all();
        run_chunk(0);
        std::unique_lock lock(mutex_);
        done_.wait(lock, [this] { return pending_ == 0; });
        job_ = nullptr;
        if (error_) std::rethrow_exception(error_);
    }

private:
    void run_chunk(int t) {
        const int begin = count_ * t / thread_count_, end = count_ * (t + 1) / thread_count_;
        try {
            for (int i = begin; i < end; ++i) invoke_(job_, i);
        } catch (...) {
            std::lock_guard lock(mutex_);
            if (!error_) error_ = std::current_exception();
        }
    }

    void work(int t) {
        unsigned long long seen = 0;
        for (;;) {
            {
                std::unique_lock lock(mutex_);
                wake_.wait(lock, [&] { return generation_ != seen; });
                seen = generation_;
                if (stopping_) return;
            }
            run_chunk(t);
            {
                std::lock_guard lock(mutex_);
                --pending_;
            }
            done_.notify_one();
        }
    }

    std::vector<std::thread> workers_;
    int thread_count_ = 1;
    std::mutex mutex_;
    std::condition_variable wake_, done_;
    unsigned long long generation_ = 0;
    bool stopping_ = false;
    void* job_ = nullptr;
    void (*invoke_)(void*, int) = nullptr;
    int count_ = 0;
    int pending_ = 0;
    std::exception_ptr error_;
};

}  // namespace maskrl::detail
