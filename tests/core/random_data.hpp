#pragma once
// Random test matrices and vectors from maskrl's own generator (fixed seeds, any build).

#include "maskrl/matrix.hpp"
#include "maskrl/random.hpp"

namespace maskrl::testing {

/// A rows x cols matrix of standard normal draws.
inline Matrix random_matrix(Eigen::Index rows, Eigen::Index cols, Rng& rng) {
    Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = static_cast<float>(rng.normal());
    return m;
}

/// n normal draws times `scale`.
inline Vector random_vector(Eigen::Index n, Rng& rng, float scale = 1.0f) {
    Vector v(n);
    for (Eigen::Index i = 0; i < n; ++i) v(i) = scale * static_cast<float>(rng.normal());
    return v;
}

}  // namespace maskrl::testing
