#pragma once
/// \file
/// The arithmetic a network's products use: float32 throughout, or bf16 inputs with float32
/// accumulation (mixed precision: master weights, gradients, optimiser state, losses, the
/// masked distribution and GAE stay float32). bf16 needs the optional oneDNN backend
/// (`maskrl/dnnl_backend.hpp`, CMake target `maskrl::dnnl`); this header needs nothing.

#include <bit>
#include <cstdint>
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

/// bf16 to float (exact).
inline float from_bf16(std::uint16_t h) {
    return std::bit_cast<float>(static_cast<std::uint32_t>(h) << 16);
}

}  // namespace maskrl
