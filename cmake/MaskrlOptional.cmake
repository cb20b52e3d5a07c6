# The optional dependencies, each found the same way by maskrl's own build and by the installed
# package config (maskrlConfig.cmake): probed in a child CMake run (MaskrlProbe.cmake), then,
# only when the probe linked a program, found here for real. Macros, so that what find_package
# sets (dnnl_VERSION, MPI_CXX_VERSION, ...) reaches the caller.

# oneDNN (libdnnl-dev), for bf16 products. Debian's dnnl-config.cmake requires OpenCL, whose
# files come with ocl-icd-opencl-dev (a package libdnnl-dev only recommends).
macro(maskrl_find_dnnl result)
    maskrl_probe(${result} NAME oneDNN PACKAGE libdnnl-dev PART "the bf16 backend (maskrl::dnnl)"
        FIND dnnl CONFIG LINK DNNL::dnnl
        SOURCE "#include <oneapi/dnnl/dnnl.h>\nint main() { return dnnl_version() ? 0 : 1; }"
        HINTS "OpenCL" ocl-icd-opencl-dev "TBB" libtbb-dev)
    if(${result})
        find_package(dnnl CONFIG QUIET)
        if(NOT dnnl_FOUND)
            set(${result} FALSE)
        endif()
    endif()
endmacro()

# MPI (libopenmpi-dev), for data-parallel training.
macro(maskrl_find_mpi result)
    maskrl_probe(${result} NAME MPI PACKAGE libopenmpi-dev
        PART "data-parallel training (maskrl::mpi)"
        FIND MPI COMPONENTS CXX LINK MPI::MPI_CXX
        SOURCE "#include <mpi.h>\nint main(int c, char** v) { MPI_Init(&c, &v); return MPI_Finalize(); }")
    if(${result})
        find_package(MPI COMPONENTS CXX QUIET)
        if(NOT MPI_CXX_FOUND)
            set(${result} FALSE)
        endif()
    endif()
endmacro()

# OpenBLAS (libopenblas-dev), for the network products through Eigen's EIGEN_USE_BLAS.
macro(maskrl_find_openblas result)
    maskrl_probe(${result} NAME OpenBLAS PACKAGE libopenblas-dev
        PART "the OpenBLAS products (maskrl::blas)" PRELUDE "set(BLA_VENDOR OpenBLAS)"
        FIND BLAS LINK BLAS::BLAS
        SOURCE "extern \"C\" void openblas_set_num_threads(int);\nextern \"C\" char* openblas_get_config(void);\nextern \"C\" char* openblas_get_corename(void);\nextern \"C\" void sgemm_(const char*, const char*, const int*, const int*, const int*, const float*, const float*, const int*, const float*, const int*, const float*, float*, const int*);\nint main() { openblas_set_num_threads(1); float a = 2, b = 3, c = 0, one = 1, zero = 0; int n = 1; sgemm_(\"N\", \"N\", &n, &n, &n, &one, &a, &n, &b, &n, &zero, &c, &n); return c == 6 && openblas_get_config() && openblas_get_corename() ? 0 : 1; }")
    if(${result})
        set(BLA_VENDOR OpenBLAS)
        find_package(BLAS QUIET)
        if(NOT BLAS_FOUND)
            set(${result} FALSE)
        endif()
    endif()
endmacro()

# ODE (libode-dev), for the rigid-body model of the navigation robot (ode_robot.hpp). Found
# through its pkg-config file by FindODE.cmake, which lies beside this file.
macro(maskrl_find_ode result)
    maskrl_probe(${result} NAME ODE PACKAGE libode-dev
        PART "the ODE robot model (maskrl::ode)"
        PRELUDE "list(APPEND CMAKE_MODULE_PATH \"${MASKRL_PROBE_CMAKE_DIR}\")"
        FIND ODE LINK ODE::ODE
        SOURCE "#include <ode/ode.h>\nint main() { if (!dInitODE2(0)) return 1; dWorldID w = dWorldCreate(); dWorldStep(w, 0.01); dWorldDestroy(w); dCloseODE(); return 0; }")
    if(${result})
        include("${MASKRL_PROBE_CMAKE_DIR}/FindODE.cmake")
        if(NOT ODE_FOUND)
            set(${result} FALSE)
        endif()
    endif()
endmacro()
