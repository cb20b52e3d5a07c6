#pragma once
/// \file
/// The optional OpenBLAS backend for the network products (CMake target maskrl::blas, Debian
/// libopenblas-dev).
///
/// It is Eigen's own mechanism: with `EIGEN_USE_BLAS` defined, Eigen sends its float and double
/// matrix products (GEMM, and the matrix-vector products) to the BLAS the program links, here
/// OpenBLAS. maskrl adds only two things, both here: a check that `MASKRL_WITH_BLAS` (what
/// maskrl::blas defines) comes with `EIGEN_USE_BLAS`, and OpenBLAS made single-threaded before
/// `main`, so that maskrl's ThreadTeam keeps the cores: each of the team's blocks is one
/// single-threaded OpenBLAS call, the blocks depend on the shape alone, and so the bits do not
/// depend on the thread count.
///
/// `EIGEN_USE_BLAS` changes what Eigen's inline templates are, so a program must define it in
/// every translation unit or in none (the one-definition rule; linking maskrl::blas does that
/// for every file of a target). The products round differently from Eigen's own kernels: the
/// same seed gives the same bits within a build, but not across the two backends.

#if defined(MASKRL_WITH_BLAS) && !defined(EIGEN_USE_BLAS)
#error "MASKRL_WITH_BLAS is defined without EIGEN_USE_BLAS: link the CMake target maskrl::blas, which defines both in every file"
#endif

#include <string>

#if defined(MASKRL_WITH_BLAS)
extern "C" {
void openblas_set_num_threads(int threads);
char* openblas_get_config(void);
char* openblas_get_corename(void);
}
#endif

namespace maskrl {

#if defined(MASKRL_WITH_BLAS)
namespace detail {
/// OpenBLAS on one thread per call, set once before main() in whichever file includes this
/// first; maskrl's ThreadTeam runs the calls in parallel.
inline const bool openblas_single_threaded = [] {
    openblas_set_num_threads(1);
    return true;
}();
}  // namespace detail
#endif

/// Which kernels compute the products in this program: "OpenBLAS <its configuration>, <core>
/// kernels" or "Eigen". A DYNAMIC_ARCH OpenBLAS (Debian's) names its build target in its
/// configuration ("... Haswell ...") but picks its kernels for the CPU it runs on when it loads
/// (OPENBLAS_CORETYPE overrides the choice); the core is the one it picked, and a different core
/// rounds differently, so it belongs with a run's record as much as the version does.
inline std::string products_backend() {
#if defined(MASKRL_WITH_BLAS)
    const std::string config = openblas_get_config();  // "OpenBLAS 0.3.21 DYNAMIC_ARCH ..."
    const char* core = openblas_get_corename();          // "Cooperlake", "Zen", "Haswell", ...
    return (config.rfind("OpenBLAS", 0) == 0 ? config : "OpenBLAS " + config) + ", " +
           (core != nullptr && *core != '\0' ? core : "unnamed") + " kernels";
#else
    return "Eigen";
#endif
}

}  // namespace maskrl
