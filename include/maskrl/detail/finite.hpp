#pragma once
/// \file
/// Finiteness read from a value's bits, for the library's NaN and infinity guards.
///
/// Under -ffast-math (-ffinite-math-only) the compiler may assume that no value is NaN or
/// infinite, and then folds std::isfinite, Eigen's allFinite and `x != x` to constants: the
/// guards that stop a diverged network, a poisoned observation or a corrupt file would pass
/// everything. A test of the exponent bits is integer arithmetic, which those flags leave alone,
/// so these hold in a program built with them (tests/portability/fast-math.cpp checks it).

#include <bit>
#include <cstdint>

namespace maskrl::detail {

/// Whether `x` is neither NaN nor infinite: its exponent bits are not all ones.
inline bool is_finite(float x) {
    return (std::bit_cast<std::uint32_t>(x) & 0x7f800000u) != 0x7f800000u;
}
/// The same for a double.
inline bool is_finite(double x) {
    return (std::bit_cast<std::uint64_t>(x) & 0x7ff0000000000000ull) != 0x7ff0000000000000ull;
}

/// Whether every coefficient of the matrix `m` (an Eigen matrix, block or Ref) is finite
/// (is_finite), whatever the floating-point flags.
template <class M>
bool all_finite(const M& m) {
    for (decltype(m.cols()) j = 0; j < m.cols(); ++j) {
        bool column = true;  // no early exit inside a column: the loop stays vectorisable
        for (decltype(m.rows()) i = 0; i < m.rows(); ++i) column &= is_finite(m.coeff(i, j));
        if (!column) return false;
    }
    return true;
}

}  // namespace maskrl::detail
