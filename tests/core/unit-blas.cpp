// The products' backend: OpenBLAS through EIGEN_USE_BLAS where maskrl::blas is linked, Eigen's
// own kernels otherwise. The bits tests of both backends are the rest of this suite ("ppo: same
// seed", "ppo: learner_threads", "mlp: forward and backward with a team"), run on OpenBLAS by
// the README's command and on Eigen's kernels by CI's sanitizer builds.
#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include "maskrl/blas.hpp"
#include "maskrl/matrix.hpp"
#include "random_data.hpp"

#if defined(MASKRL_WITH_BLAS)
extern "C" int openblas_get_num_threads(void);
extern "C" char* openblas_get_corename(void);
#endif

TEST_CASE("blas: the program names its products' backend, and OpenBLAS runs on one thread") {
    const std::string backend = maskrl::products_backend();
#if defined(MASKRL_WITH_BLAS)
    CHECK(backend.rfind("OpenBLAS ", 0) == 0);
    // the kernels OpenBLAS chose for this CPU, not only the build target its configuration names
    const std::string kernels = std::string(", ") + openblas_get_corename() + " kernels";
    CHECK(backend.size() > kernels.size());
    CHECK(backend.compare(backend.size() - kernels.size(), kernels.size(), kernels) == 0);
    // set by blas.hpp before main, so that the ThreadTeam keeps the cores
    CHECK(openblas_get_num_threads() == 1);
#else
    CHECK(backend == "Eigen");
#endif
}

TEST_CASE("blas: a layer's product agrees with a double-precision reference") {
    // 256 x 512 weights on a batch of 64: the GEMM path of either backend. Summed in float32 in
    // any order (and with fused multiply-adds), each entry is within gamma_512 = 512 u / (1 -
    // 512 u), u = 2^-24, of sum |a w| from the exact value; a wrong kernel (a transposed or
    // skipped block) is off by the order of the entries themselves.
    maskrl::Rng rng(17);
    const maskrl::Matrix w = maskrl::testing::random_matrix(256, 512, rng);
    const maskrl::Matrix x = maskrl::testing::random_matrix(512, 64, rng);
    maskrl::Matrix z(256, 64);
    z.noalias() = w * x;
    const Eigen::MatrixXd reference = w.cast<double>() * x.cast<double>();
    const Eigen::MatrixXd scale = w.cast<double>().cwiseAbs() * x.cast<double>().cwiseAbs();
    const double worst =
        ((z.cast<double>() - reference).cwiseAbs().array() / scale.array()).maxCoeff();
    const double u = std::ldexp(1.0, -24);
    CHECK(worst <= 512 * u / (1 - 512 * u));
}
