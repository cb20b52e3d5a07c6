#pragma once
/// \file
/// The arithmetic a network's products use: float32 throughout, or bf16 inputs with float32
/// accumulation (mixed precision: master weights, gradients, optimiser state, losses, the
/// masked distribution and GAE stay float32). bf16 needs the optional oneDNN backend
/// (`maskrl/detail/dnnl_backend.hpp`, CMake target `maskrl::dnnl`); this header needs nothing.

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string_view>

namespace maskrl {

/// Precision of the network products.
enum class Precision : int {
    fp32 = 0,  ///< float32 everywhere (Eigen)
    bf16 = 1,  ///< bf16 inputs, float32 accumulation and output (oneDNN), where it pays
};

inline std::string_view to_string(Precision p) { return p == Precision::bf16 ? "bf16" : "fp32"; }

inline std::optional<Precision> parse_precision(std::string_view name) {
    if (name == "fp32") return Precision::fp32;
    if (name == "bf16") return Precision::bf16;
    return std::nullopt;
}

/// float to bf16, rounded to nearest, ties to even (NaN stays a quiet NaN).
inline std::uint16_t to_bf16(float x) {
    const auto bits = std::bit_cast<std::uint32_t>(x);
    if ((bits & 0x7fffffffu) > 0x7f800000u)
        return static_cast<std::uint16_t>((bits >> 16) | 0x0040u);
    const std::uint32_t rounding = 0x7fffu + ((bits >> 16) & 1u);
    return static_cast<std::uint16_t>((bits + rounding) >> 16);
}

/// `n` floats from `x` to bf16 in `out`, each as to_bf16() rounds it. Written without a branch
/// so the compiler vectorises it (a scalar loop over to_bf16() made the Adam step that writes
/// the copy about 1.4 times slower).
inline void to_bf16(const float* __restrict x, std::uint16_t* __restrict out, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
        std::uint32_t bits;
        std::memcpy(&bits, x + i, sizeof bits);
        const std::uint32_t rounded = (bits + 0x7fffu + ((bits >> 16) & 1u)) >> 16;
        const std::uint32_t quiet = (bits >> 16) | 0x0040u;
        out[i] = static_cast<std::uint16_t>((bits & 0x7fffffffu) > 0x7f800000u ? quiet : rounded);
    }
}

/// bf16 to float (exact).
inline float from_bf16(std::uint16_t h) {
    return std::bit_cast<float>(static_cast<std::uint32_t>(h) << 16);
}

}  // namespace maskrl
