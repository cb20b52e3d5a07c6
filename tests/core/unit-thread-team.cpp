// ThreadTeam: fork-join chunks on any team size, errors reaching the caller, one job at a time,
// and the gate that runs jobs on the caller alone while the team loses time.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <stdexcept>
#include <vector>

#include "maskrl/detail/team_gate.hpp"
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
    // The 20 jobs are fewer than the gate's window, so the gate never runs one alone (where
    // chunk 0 would wait out its 2 s).
    static_assert(detail::TeamGate::window > 20);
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

namespace {

// Records `jobs` team jobs of 8 chunks in which the caller ran 4 chunks in `own` seconds and
// spent `overhead` seconds waking the team and waiting for the others' chunks.
void record_jobs(detail::TeamGate& gate, int jobs, double own, double overhead) {
    for (int j = 0; j < jobs; ++j) {
        REQUIRE(gate.next_on_team());
        gate.record(own, 4, overhead, 8);
    }
}

// Runs jobs until the gate sends one to the team; returns how many it ran alone first.
int jobs_alone(detail::TeamGate& gate) {
    int alone = 0;
    while (!gate.next_on_team()) ++alone;
    return alone;
}

}  // namespace

TEST_CASE("thread team gate: a losing window sends stretches to the caller, doubling") {
    using detail::TeamGate;
    TeamGate gate(2);
    // each job saves 400 us (the other 4 chunks at the caller's pace) and waits 5 ms
    record_jobs(gate, TeamGate::window - 1, 400e-6, 5e-3);
    CHECK(gate.serial_left() == 0);  // a window not yet full decides nothing
    gate.record(400e-6, 4, 5e-3, 8);
    CHECK(gate.serial_left() == TeamGate::window);
    int stretch = TeamGate::window;
    for (int round = 0; round < 10; ++round) {
        CHECK(jobs_alone(gate) == stretch);
        gate.record(400e-6, 4, 5e-3, 8);  // the probe's first job goes to the team, counted
        record_jobs(gate, TeamGate::window - 1, 400e-6, 5e-3);
        stretch = std::min(2 * stretch, TeamGate::max_serial_jobs);
        CHECK(gate.serial_left() == stretch);
    }
    CHECK(stretch == TeamGate::max_serial_jobs);
    // the machine is free again: a winning probe window gives the team back at once, and the
    // next loss starts again from the shortest stretch
    CHECK(jobs_alone(gate) == TeamGate::max_serial_jobs);
    gate.record(400e-6, 4, 20e-6, 8);
    record_jobs(gate, TeamGate::window - 1, 400e-6, 20e-6);
    CHECK(gate.serial_left() == 0);
    record_jobs(gate, 3 * TeamGate::window, 400e-6, 20e-6);
    CHECK(gate.serial_left() == 0);
    record_jobs(gate, TeamGate::window, 400e-6, 5e-3);
    CHECK(gate.serial_left() == TeamGate::window);
}

TEST_CASE("thread team gate: a window is judged on its sum, not on one stalled job") {
    using detail::TeamGate;
    TeamGate gate(2);
    // 31 jobs save 380 us each (11.8 ms in all); one stall of 8 ms leaves the team ahead
    record_jobs(gate, TeamGate::window - 1, 400e-6, 20e-6);
    gate.record(400e-6, 4, 8e-3, 8);
    CHECK(gate.serial_left() == 0);
    // stalls in 2 jobs of 32 (16 ms) cost more than the other 30 save (11.4 ms)
    record_jobs(gate, TeamGate::window - 2, 400e-6, 20e-6);
    record_jobs(gate, 2, 400e-6, 8e-3);
    CHECK(gate.serial_left() == TeamGate::window);
}

TEST_CASE("thread team gate: workers that run too few of the chunks lose the window") {
    using detail::TeamGate;
    // the workers ran every chunk while the caller waited: the team did all the work
    TeamGate gate(2);
    for (int j = 0; j < TeamGate::window; ++j) gate.record(0, 0, 1e-3, 8);
    CHECK(gate.serial_left() == 0);
    // the caller ran every chunk: the time the team saved is nil, its wake-up is not
    for (int j = 0; j < TeamGate::window; ++j) gate.record(400e-6, 8, 5e-6, 8);
    CHECK(gate.serial_left() == TeamGate::window);
    // 1 chunk of 16 on the worker (6 %, under a quarter of its fair 50 %) loses the window
    // though the time saved exceeds the overhead; 3 of 16 (19 %) win it
    TeamGate few(2), enough(2);
    for (int j = 0; j < TeamGate::window; ++j) {
        few.record(15 * 10e-6, 15, 1e-6, 16);
        enough.record(13 * 10e-6, 13, 1e-6, 16);
    }
    CHECK(few.serial_left() == TeamGate::window);
    CHECK(enough.serial_left() == 0);
    // a fair share grows with the team: 8 threads that run 3 of 16 chunks (19 %, under a
    // quarter of 7/8) lose
    TeamGate eight(8);
    for (int j = 0; j < TeamGate::window; ++j) eight.record(13 * 10e-6, 13, 1e-6, 16);
    CHECK(eight.serial_left() == TeamGate::window);
}

TEST_CASE("thread team: a starved worker sends jobs to the caller, with the same results") {
    // Every chunk a worker runs sleeps 2 ms, as if the system had preempted it: each team job
    // in which the worker takes part waits 2 ms for work the caller does in some 30 us, and in
    // the others the worker ran none of the chunks; so every window loses on either count, and
    // the team runs jobs 0-31, 64-95 and 160-191 of 300, the caller alone the other 204 (the
    // stretches alone double: 32, 64, 128, the last lasting to job 319).
    constexpr int jobs = 300, chunks = 8;
    const auto values = [](ThreadTeam& team, bool starve) {
        const auto caller = std::this_thread::get_id();
        std::vector<float> out(static_cast<std::size_t>(jobs * chunks));
        for (int j = 0; j < jobs; ++j)
            team.parallel_for(chunks, [&](int c) {
                if (starve && std::this_thread::get_id() != caller)
                    std::this_thread::sleep_for(std::chrono::milliseconds(2));
                float v = 0.1f * static_cast<float>(j + 1);
                // long enough for the worker to wake and claim a chunk, most jobs
                for (int k = 0; k < 2000; ++k) v = std::sin(v * 1.7f + static_cast<float>(c));
                out[static_cast<std::size_t>(j * chunks + c)] = v;
            });
        return out;
    };
    ThreadTeam alone(1), starved(2);
    const auto expected = values(alone, false);
    const auto got = values(starved, true);
    CHECK(alone.jobs_alone() == 0);  // a team of one has no gate: it never had a choice
    CHECK(starved.jobs_alone() == 32 + 64 + 108);
    REQUIRE(got.size() == expected.size());
    CHECK(std::memcmp(got.data(), expected.data(), got.size() * sizeof(float)) == 0);
    // in the stretch alone too, an exception reaches the caller after every other chunk ran,
    // and a job started from inside a job is refused
    std::vector<int> hits(chunks);
    CHECK_THROWS_WITH_AS(starved.parallel_for(chunks,
                                              [&](int c) {
                                                  ++hits[static_cast<std::size_t>(c)];
                                                  if (c == 3) throw std::runtime_error("chunk 3");
                                              }),
                         "chunk 3", std::runtime_error);
    for (int h : hits) CHECK(h == 1);
    CHECK_THROWS_AS(starved.parallel_for(2, [&](int) { starved.parallel_for(2, [](int) {}); }),
                    std::logic_error);
    CHECK(starved.jobs_alone() == 32 + 64 + 108 + 2);
}
