#pragma once
// Inputs the benchmarks share.
#include <cstdint>

#include <maskrl/matrix.hpp>
#include <maskrl/random.hpp>

namespace bench_data {

/// A rows x cols matrix of standard normal draws from `seed`.
inline maskrl::Matrix random_matrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
    maskrl::Rng rng(seed);
    maskrl::Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = static_cast<float>(rng.normal());
    return m;
}

}  // namespace bench_data
