#pragma once
/// \file
/// The matrix and vector types maskrl computes with (Eigen's core, and blas.hpp for the
/// optional OpenBLAS products).
///
/// A batch is a matrix with one *column* per sample (features x batch), so every network
/// layer is one product `W * A` with no transposes.

#include <Eigen/Core>

#include "maskrl/blas.hpp"

namespace maskrl {

/// Column-major matrix of `T`, features x batch.
template <class T>
using MatrixOf = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
/// Column vector of `T`.
template <class T>
using VectorOf = Eigen::Matrix<T, Eigen::Dynamic, 1>;

using Matrix = MatrixOf<float>;  ///< column-major float matrix, features x batch
using Vector = VectorOf<float>;  ///< float column vector

/// A batch of masks: actions x batch, `true` = allowed.
using MaskMatrix = Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic>;

}  // namespace maskrl
