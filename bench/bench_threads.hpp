#pragma once
// Threads for the benchmarks that use a ThreadTeam: MASKRL_BENCH_THREADS, else every core.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <thread>

inline int bench_threads() {
    if (const char* s = std::getenv("MASKRL_BENCH_THREADS")) {
        const int n = std::atoi(s);
        if (n >= 1 && n <= 256) return n;
        std::fprintf(stderr, "MASKRL_BENCH_THREADS=%s is out of range 1..256; using 1\n", s);
        return 1;
    }
    return static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 256u));
}
