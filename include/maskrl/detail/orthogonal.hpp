#pragma once
/// \file
/// Random orthogonal matrices, the initialisation PPO implementations give their networks
/// (Mlp, Gru).

#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>

#include "maskrl/matrix.hpp"
#include "maskrl/random.hpp"

namespace maskrl {

/// A `rows` x `cols` matrix with orthonormal columns (rows >= cols) or rows (rows < cols),
/// uniformly distributed: the QR factorisation of a Gaussian matrix, with the signs of R's
/// diagonal folded into Q.
template <class T>
MatrixOf<T> random_orthogonal(Eigen::Index rows, Eigen::Index cols, Rng& rng) {
    using Matrix = MatrixOf<T>;
    const Eigen::Index big = std::max(rows, cols), small = std::min(rows, cols);
    Matrix g(big, small);
    for (Eigen::Index j = 0; j < small; ++j)
        for (Eigen::Index i = 0; i < big; ++i) g(i, j) = static_cast<T>(rng.normal());
    Eigen::HouseholderQR<Matrix> qr(g);
    Matrix q = qr.householderQ() * Matrix::Identity(big, small);
    const Matrix r = qr.matrixQR().topLeftCorner(small, small);
    for (Eigen::Index j = 0; j < small; ++j)
        if (r(j, j) < 0) q.col(j) *= T(-1);
    if (rows >= cols) return q;
    return q.transpose();
}

// Compiled once in src/instances.cpp for programs that link it (MASKRL_EXTERN_TEMPLATES,
// maskrl's own build); everywhere else, in each file that uses them.
#if defined(MASKRL_EXTERN_TEMPLATES)
extern template MatrixOf<float> random_orthogonal<float>(Eigen::Index, Eigen::Index, Rng&);
#endif

}  // namespace maskrl
