// ThreadTeam: fork-join chunks on any team size, errors reaching the caller, one job at a time.
#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <stdexcept>
#include <vector>

#include "maskrl/thread_team.hpp"

using namespace maskrl;

TEST_CASE("thread team: every chunk runs exactly once, on any team size") {
    for (int threads : {1, 2, 3, 4}) {
        ThreadTeam team(threads);
        CHECK(team.size() == threads);
        for (int chunks : {0, 1, 2, 5, 64, 1000}) {
            std::vector<std::atomic<int>> hits(static_cast<std::size_t>(chunks));
            for (int round = 0; round < 3; ++round)
                team.parallel_for(chunks, [&](int c) { hits[static_cast<std::size_t>(c)]++; });
            for (auto& h : hits) CHECK(h.load() == 3);
        }
    }
}

TEST_CASE("thread team: an exception in a chunk reaches the caller and the team keeps working") {
    ThreadTeam team(2);
    // chunk 7 lies in the second thread's share
    CHECK_THROWS_WITH_AS(team.parallel_for(8,
                                           [](int c) {
                                               if (c == 7) throw std::runtime_error("chunk 7");
                                           }),
                         "chunk 7", std::runtime_error);
    std::atomic<int> sum = 0;
    team.parallel_for(8, [&](int c) { sum += c; });
    CHECK(sum.load() == 28);
    CHECK_THROWS_AS(ThreadTeam(0), std::invalid_argument);
    CHECK_THROWS_AS(ThreadTeam(257), std::invalid_argument);
}

TEST_CASE("chunk_count: powers of two, from the work alone") {
    CHECK(chunk_count(0) == 1);
    CHECK(chunk_count((1 << 21) - 1) == 1);
    CHECK(chunk_count(1 << 21) == 2);
    CHECK(chunk_count(1 << 22) == 4);
    CHECK(chunk_count(1e12) == 8);
    CHECK(chunk_count(1e12, 1 << 20, 64) == 64);
}

TEST_CASE("thread team: a second job while one runs is refused, not run wrong") {
    ThreadTeam team(2);
    CHECK_THROWS_AS(team.parallel_for(2, [&](int) { team.parallel_for(2, [](int) {}); }),
                    std::logic_error);
    std::atomic<int> sum = 0;
    team.parallel_for(4, [&](int c) { sum += c; });  // still usable afterwards
    CHECK(sum.load() == 6);
}

TEST_CASE("thread team: any thread runs the chunks left, so none waits for a fixed share") {
    // Chunk 0 waits until every other chunk has run. With a fixed share per thread (chunks
    // [0, 4) for the caller, [4, 8) for the worker) chunks 1 to 3 would wait behind chunk 0
    // on the same thread; with chunks claimed one at a time the other thread runs them all.
    ThreadTeam team(2);
    for (int round = 0; round < 20; ++round) {
        std::atomic<int> others{0};
        std::atomic<bool> waited_out{false};
        team.parallel_for(8, [&](int c) {
            if (c != 0) {
                ++others;
                others.notify_all();
                return;
            }
            const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(2);
            while (others.load() < 7) {
                if (std::chrono::steady_clock::now() > give_up) {
                    waited_out = true;
                    return;
                }
                std::this_thread::yield();
            }
        });
        REQUIRE_FALSE(waited_out.load());
        CHECK(others.load() == 7);
    }
}
