#pragma once
/// \file
/// What this process may allocate, and the check that a network's parameters fit in it, so
/// that a network too large for the machine is refused by name instead of ending in
/// std::bad_alloc or in the system's out-of-memory killer.

#include <algorithm>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#if __has_include(<unistd.h>) && __has_include(<sys/resource.h>)
#include <sys/resource.h>
#include <unistd.h>
#define MASKRL_HAS_POSIX_MEMORY_QUERY 1
#endif

namespace maskrl {

/// The memory this process may use: the machine's physical memory, or the address-space limit
/// (`ulimit -v`) where that is lower; the largest double where neither can be read.
inline double usable_memory_bytes() {
    double limit = std::numeric_limits<double>::max();
#ifdef MASKRL_HAS_POSIX_MEMORY_QUERY
    const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
    if (pages > 0 && page > 0) limit = static_cast<double>(pages) * static_cast<double>(page);
    rlimit address_space{};
    if (getrlimit(RLIMIT_AS, &address_space) == 0 && address_space.rlim_cur != RLIM_INFINITY)
        limit = std::min(limit, static_cast<double>(address_space.rlim_cur));
#endif
    return limit;
}

namespace detail {

/// "1.23 GB".
inline std::string gigabytes(double bytes) {
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.3g GB", bytes / 1e9);
    return buf;
}

/// Throws std::invalid_argument when a network of `parameters` values of `value_bytes` each,
/// with a gradient of the same size, needs more than `available` bytes; `what` names the
/// network ("Mlp of sizes [...]").
inline void check_network_memory(const std::string& what, double parameters, double value_bytes,
                                 double available = usable_memory_bytes()) {
    const double bytes = 2 * parameters * value_bytes;
    if (bytes <= available) return;
    char count[32];
    std::snprintf(count, sizeof count, "%.4g", parameters);
    throw std::invalid_argument(what + ": " + count + " parameters need " + gigabytes(bytes) +
                                " with their gradients, more than the " +
                                gigabytes(available) + " this process may use");
}

}  // namespace detail
}  // namespace maskrl
