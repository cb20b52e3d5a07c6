#pragma once
/// \file
/// FNV-1a, the 64-bit hash of checkpoint checksums and of the data-parallel parameter check.

#include <cstdint>
#include <span>
#include <string_view>

namespace maskrl {

/// FNV-1a over `bytes`, continuing from `hash` (the offset basis when starting).
inline std::uint64_t fnv1a(std::span<const unsigned char> bytes,
                           std::uint64_t hash = 0xcbf29ce484222325ULL) {
    for (const unsigned char b : bytes) hash = (hash ^ b) * 0x100000001b3ULL;
    return hash;
}

/// fnv1a over the bytes of a string.
inline std::uint64_t fnv1a(std::string_view bytes) {
    return fnv1a(std::span<const unsigned char>(
        reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size()));
}

namespace detail {

/// fnv1a of a string (the checkpoint checksum's name for it).
inline std::uint64_t fnv1a64(std::string_view bytes) { return fnv1a(bytes); }

}  // namespace detail
}  // namespace maskrl
