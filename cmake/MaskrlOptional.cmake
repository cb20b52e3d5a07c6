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
