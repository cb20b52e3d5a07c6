#pragma once
// Counts every allocation of a test program: the global operator new (the standard library) is
// replaced, and malloc is wrapped (`-Wl,--wrap=malloc` on the program in tests/CMakeLists.txt:
// Eigen's and C's own allocations). Include it in exactly one file of the program: it defines
// the replacement functions, which a program may hold only once.

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace test_allocations {
/// Allocations so far, on every thread.
inline std::atomic<long long> count{0};
}  // namespace test_allocations

extern "C" void* __real_malloc(std::size_t size);
extern "C" void* __wrap_malloc(std::size_t size) {
    ++test_allocations::count;
    return __real_malloc(size);
}

// A replaced operator new and delete pair on malloc and free (g++ 12 mistakes the pair for a
// mismatch).
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
    ++test_allocations::count;
    if (void* p = __real_malloc(size == 0 ? 1 : size)) return p;  // counted once, here
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
