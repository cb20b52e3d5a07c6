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

namespace {

// Runs the jobs a new team's gate sends to the caller alone (the first window), so that the
// next job surely goes to the team. Each chunk of them takes `chunk` of wall time, which sets
// the caller's pace the team is then held to.
void run_first_window(ThreadTeam& team, std::chrono::microseconds chunk = {}) {
    for (int j = 0; j < detail::TeamGate::window; ++j)
        team.parallel_for(2, [&](int) { std::this_thread::sleep_for(chunk); });
}

}  // namespace

TEST_CASE("thread team: an exception in a chunk reaches the caller and the team keeps working") {
    ThreadTeam team(2);
    // a new team's caller runs the first window alone, where an exception also reaches it
    // after every other chunk ran
    std::vector<int> hits(8);
    CHECK_THROWS_WITH_AS(team.parallel_for(8,
                                           [&](int c) {
                                               ++hits[static_cast<std::size_t>(c)];
                                               if (c == 3) throw std::runtime_error("chunk 3");
                                           }),
                         "chunk 3", std::runtime_error);
    for (int h : hits) CHECK(h == 1);
    CHECK(team.jobs_alone() == 1);
    run_first_window(team);
    // on the team: chunk 7 lies in the second thread's share
    const long long alone = team.jobs_alone();
    CHECK_THROWS_WITH_AS(team.parallel_for(8,
                                           [](int c) {
                                               if (c == 7) throw std::runtime_error("chunk 7");
                                           }),
                         "chunk 7", std::runtime_error);
    CHECK(team.jobs_alone() == alone);
    std::atomic<int> sum = 0;
    team.parallel_for(8, [&](int c) { sum += c; });
    CHECK(sum.load() == 28);
    // two chunks raise, one in each thread's share: every chunk still runs, and the error is
    // the lowest chunk's on the team, alone and on a team of one, whichever ran first (the
    // second thread's chunk 6 sleeps less, so it usually raises first)
    ThreadTeam one(1);
    for (ThreadTeam* t : {&team, &one}) {
        for (int round = 0; round < 20; ++round) {
            std::vector<std::atomic<int>> ran(8);
            CHECK_THROWS_WITH_AS(
                t->parallel_for(8,
                                [&](int c) {
                                    ran[static_cast<std::size_t>(c)] = 1;
                                    if (c == 2) {
                                        std::this_thread::sleep_for(std::chrono::microseconds(200));
                                        throw std::runtime_error("chunk 2");
                                    }
                                    if (c == 6) throw std::runtime_error("chunk 6");
                                }),
                "chunk 2", std::runtime_error);
            for (const auto& r : ran) CHECK(r.load() == 1);
        }
    }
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
    // The first window (alone) sets the caller's pace at 10 ms a chunk, which the 20 team jobs
    // beat by far, and they are fewer than a window: the gate runs none of them alone (where
    // chunk 0 would wait out its 2 s). At 1 ms a chunk a worker woken 9 ms late (4 runnable
    // threads on 2 busy cores under ctest --parallel 2) put a job more than the gate's 1 ms
    // behind the caller's pace, and the next job went to the caller alone; at 10 ms it would
    // take 80 ms late (the first window takes 0.64 s).
    static_assert(detail::TeamGate::window > 20);
    ThreadTeam team(2);
    run_first_window(team, std::chrono::milliseconds(10));
    const long long alone = team.jobs_alone();
    CHECK(alone == detail::TeamGate::window);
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
    CHECK(team.jobs_alone() == alone);
}

namespace {

using detail::TeamGate;

// Runs the gate's stretch alone with jobs of 8 chunks of `wall` seconds each; returns how
// many jobs it ran alone.
int run_alone(TeamGate& gate, double wall) {
    int alone = 0;
    while (!gate.next_on_team()) {
        gate.record_alone(wall, 8);
        ++alone;
    }
    return alone;
}

// Records `jobs` team jobs of 8 chunks of `wall` seconds each, the caller running 4 of them.
void record_jobs(TeamGate& gate, int jobs, double wall) {
    for (int j = 0; j < jobs; ++j) {
        if (j > 0) REQUIRE(gate.next_on_team());
        gate.record_team(wall, 4, 8);
    }
}

}  // namespace

TEST_CASE("thread team gate: it starts alone, and measures the caller's pace") {
    TeamGate gate(2);
    CHECK(gate.serial_left() == TeamGate::window);
    CHECK(run_alone(gate, 400e-6) == TeamGate::window);  // 8 chunks in 400 us
    CHECK(gate.alone_seconds_per_chunk() == doctest::Approx(50e-6));
}

TEST_CASE("thread team gate: a losing window sends stretches to the caller, doubling") {
    TeamGate gate(2);
    run_alone(gate, 400e-6);  // alone: 400 us a job
    // on the team 410 us: behind by 10 us a job, 320 us over the window, less than a stall,
    // so the window runs to its end and is lost there
    record_jobs(gate, TeamGate::window - 1, 410e-6);
    CHECK(gate.serial_left() == 0);  // a window not yet full decides nothing
    gate.record_team(410e-6, 4, 8);
    CHECK(gate.serial_left() == TeamGate::window);
    int stretch = TeamGate::window;
    for (int round = 0; round < 10; ++round) {
        CHECK(run_alone(gate, 400e-6) == stretch);
        record_jobs(gate, TeamGate::window, 410e-6);  // the probe's first job is the one
        stretch = std::min(2 * stretch, TeamGate::max_serial_jobs);  // run_alone let go
        CHECK(gate.serial_left() == stretch);
    }
    CHECK(stretch == TeamGate::max_serial_jobs);
    // the machine is free again: a winning probe window gives the team back at once, and the
    // next loss starts again from the shortest stretch
    CHECK(run_alone(gate, 400e-6) == TeamGate::max_serial_jobs);
    record_jobs(gate, TeamGate::window, 250e-6);
    CHECK(gate.serial_left() == 0);
    record_jobs(gate, 3 * TeamGate::window, 250e-6);
    CHECK(gate.serial_left() == 0);
    record_jobs(gate, TeamGate::window, 410e-6);
    CHECK(gate.serial_left() == TeamGate::window);
}

TEST_CASE("thread team gate: a window is judged on its sum, and ends once a stall behind") {
    // alone: 50 us a chunk; on the team 31 jobs of 220 us are 5.58 ms ahead, so that a stall
    // of 5 ms in the last (4.6 ms behind the caller's pace) leaves the window won
    TeamGate gate(2);
    run_alone(gate, 400e-6);
    record_jobs(gate, TeamGate::window - 1, 220e-6);
    REQUIRE(gate.next_on_team());
    gate.record_team(5e-3, 4, 8);
    CHECK(gate.serial_left() == 0);
    // stalls of 4 ms in 2 jobs (7.2 ms behind) cost more than 30 fast ones save (5.4 ms): the
    // second stall puts the window 1.8 ms behind, more than a stall's allowance, and ends it
    record_jobs(gate, TeamGate::window - 2, 220e-6);
    REQUIRE(gate.next_on_team());
    gate.record_team(4e-3, 4, 8);
    CHECK(gate.serial_left() == 0);
    REQUIRE(gate.next_on_team());
    gate.record_team(4e-3, 4, 8);
    CHECK(gate.serial_left() == TeamGate::window);
    // a window that starts 2.6 ms behind ends at its first job
    run_alone(gate, 400e-6);
    gate.record_team(3e-3, 4, 8);
    CHECK(gate.serial_left() == 2 * TeamGate::window);
}

TEST_CASE("thread team gate: the caller's pace is measured again after a run of won windows") {
    TeamGate gate(2);
    run_alone(gate, 400e-6);
    for (int w = 1; w < TeamGate::windows_between_references; ++w) {
        record_jobs(gate, TeamGate::window, 250e-6);
        REQUIRE(gate.serial_left() == 0);
    }
    record_jobs(gate, TeamGate::window, 250e-6);
    CHECK(gate.serial_left() == TeamGate::window);  // a stretch alone, not a loss
    CHECK(run_alone(gate, 800e-6) == TeamGate::window);  // the machine got slower
    CHECK(gate.alone_seconds_per_chunk() == doctest::Approx(100e-6));
    // after it the team goes on winning, from the shortest stretch
    record_jobs(gate, TeamGate::window, 600e-6);
    CHECK(gate.serial_left() == 0);
    record_jobs(gate, TeamGate::window, 820e-6);  // 20 us a job behind: lost at its end
    CHECK(gate.serial_left() == TeamGate::window);
}

TEST_CASE("thread team gate: workers that run too few of the chunks lose the window") {
    // every team job here beats the caller's pace (50 us a chunk) by far
    const auto gate_after = [](int threads, int own_chunks) {
        TeamGate gate(threads);
        run_alone(gate, 400e-6);
        for (int j = 0; j < TeamGate::window; ++j) {
            if (j > 0) REQUIRE(gate.next_on_team());
            gate.record_team(200e-6, own_chunks, 16);
        }
        return gate.serial_left();
    };
    // the workers ran every chunk while the caller waited: the team did all the work
    CHECK(gate_after(2, 0) == 0);
    // the caller ran every chunk: whatever the clock says, the workers did not help
    CHECK(gate_after(2, 16) == TeamGate::window);
    // 1 chunk of 16 on the worker (6 %, under a quarter of its fair 50 %) loses the window;
    // 3 of 16 (19 %) win it
    CHECK(gate_after(2, 15) == TeamGate::window);
    CHECK(gate_after(2, 13) == 0);
    // a fair share grows with the team: 8 threads that run 3 of 16 chunks (19 %, under a
    // quarter of 7/8) lose
    CHECK(gate_after(8, 13) == TeamGate::window);
}

TEST_CASE("thread team: a starved worker sends jobs to the caller, with the same results") {
    // Every chunk a worker runs sleeps 2 ms, as if the system had preempted it: a team job in
    // which the worker takes part falls 2 ms behind the caller's pace alone (some 30 us a
    // chunk), which ends its window at once, and a window in which the worker takes no part
    // is lost at its end (the worker ran none of the chunks). The gate starts alone (jobs 0 to
    // 31); if every window ran whole (32 jobs) the stretches alone (32, 64, 128, the last
    // lasting past job 300) would leave 204 of the 300 jobs to the caller alone; windows that
    // end early leave it more.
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
    CHECK(starved.jobs_alone() >= 32 + 64 + 108);
    CHECK(starved.jobs_alone() < jobs);
    REQUIRE(got.size() == expected.size());
    CHECK(std::memcmp(got.data(), expected.data(), got.size() * sizeof(float)) == 0);
    CHECK_THROWS_AS(starved.parallel_for(2, [&](int) { starved.parallel_for(2, [](int) {}); }),
                    std::logic_error);
}
