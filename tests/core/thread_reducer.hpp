#pragma once
// A Reducer whose ranks are threads of one process (for tests of the data-parallel path without
// MPI): sums are added in rank order, as maskrl::MpiReducer adds them.

#include <barrier>
#include <cstring>
#include <span>
#include <vector>

#include "maskrl/data_parallel.hpp"

namespace maskrl::testing {

/// What the ranks of one ThreadReducer group share.
class ThreadGroup {
  public:
    explicit ThreadGroup(int size) : size_(size), sync_(size), parts_(size) {}
    int size() const { return size_; }

  private:
    friend class ThreadReducer;
    int size_;
    std::barrier<> sync_;
    std::vector<std::vector<unsigned char>> parts_;  // each rank's bytes of the call in flight
    std::vector<unsigned char> total_;
};

class ThreadReducer final : public Reducer {
  public:
    ThreadReducer(ThreadGroup& group, int rank) : group_(group), rank_(rank) {}
    int rank() const override { return rank_; }
    int size() const override { return group_.size(); }
    void sum(std::span<float> values) override { ordered_sum(values); }
    void sum(std::span<double> values) override { ordered_sum(values); }
    std::vector<std::vector<unsigned char>> all_gather(
        std::span<const unsigned char> bytes) override {
        group_.parts_[rank_].assign(bytes.begin(), bytes.end());
        group_.sync_.arrive_and_wait();
        std::vector<std::vector<unsigned char>> out = group_.parts_;
        group_.sync_.arrive_and_wait();
        return out;
    }

  private:
    template <class T>
    void ordered_sum(std::span<T> values) {
        const auto* bytes = reinterpret_cast<const unsigned char*>(values.data());
        group_.parts_[rank_].assign(bytes, bytes + values.size_bytes());
        group_.sync_.arrive_and_wait();
        if (rank_ == 0) {
            std::vector<T> total(values.size());
            std::memcpy(total.data(), group_.parts_[0].data(), values.size_bytes());
            for (int r = 1; r < group_.size(); ++r) {
                const auto* part = reinterpret_cast<const T*>(group_.parts_[r].data());
                for (std::size_t i = 0; i < total.size(); ++i) total[i] += part[i];
            }
            const auto* t = reinterpret_cast<const unsigned char*>(total.data());
            group_.total_.assign(t, t + values.size_bytes());
        }
        group_.sync_.arrive_and_wait();
        std::memcpy(values.data(), group_.total_.data(), values.size_bytes());
        group_.sync_.arrive_and_wait();
    }

    ThreadGroup& group_;
    int rank_;
};

}  // namespace maskrl::testing
