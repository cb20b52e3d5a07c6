cmake_minimum_required(VERSION 3.21)
project(maskrl VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Header-only C++20 library for reinforcement learning with invalid-action masking")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(MASKRL_BUILD_TESTS "Build the maskrl unit tests" ${PROJECT_IS_TOP_LEVEL})
option(MASKRL_BUILD_EXAMPLES "Build the maskrl examples (maskrl-nav)" ${PROJECT_IS_TOP_LEVEL})
option(MASKRL_BUILD_BENCHMARKS "Build the maskrl benchmarks (maskrl-bench)" ${PROJECT_IS_TOP_LEVEL})
option(MASKRL_INSTALL "Generate maskrl's install rules" ${PROJECT_IS_TOP_LEVEL})
option(MASKRL_NATIVE "Build our examples, tests and benchmarks with -march=native (never the library)" ON)
option(MASKRL_OPENMP "Link our programs with OpenMP (Eigen's own threading; off: maskrl's ThreadTeam threads the products)" OFF)
option(MASKRL_SANITIZE "Build tests with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MASKRL_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(MASKRL_DNNL "Build the optional oneDNN backend, maskrl::dnnl (bf16 products; Debian: libdnnl-dev)" ON)
option(MASKRL_BLAS "Build the optional OpenBLAS products, maskrl::blas (Eigen's EIGEN_USE_BLAS; Debian: libopenblas-dev), and use them in our programs" ON)
option(MASKRL_MPI "Build the optional MPI part, maskrl::mpi (data-parallel training; Debian: libopenmpi-dev openmpi-bin)" ON)
option(MASKRL_ODE "Build the optional ODE robot model, maskrl::ode (rigid-body physics for the navigation task; Debian: libode-dev)" ON)

# A missing dependency stops configuration with the Debian package that provides it.
function(maskrl_require package debian)
    find_package(${package} ${ARGN} QUIET CONFIG)
    if(NOT ${package}_FOUND)
        message(FATAL_ERROR "maskrl needs ${package}: install it with `apt-get install ${debian}`")
    endif()
endfunction()

maskrl_require(Eigen3 libeigen3-dev 3.4)

add_library(maskrl INTERFACE)
add_library(maskrl::maskrl ALIAS maskrl)
target_compile_features(maskrl INTERFACE cxx_std_20)
target_link_libraries(maskrl INTERFACE Eigen3::Eigen)
target_include_directories(maskrl INTERFACE
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)

# maskrl::instances, for users: links the core, adds src/instances.cpp (the float networks and
# PPO's learner, explicitly instantiated) to the sources of the target that links it, and
# defines MASKRL_EXTERN_TEMPLATES in its files, so that those parts are compiled once for the
# program instead of once in every file that trains (docs/BENCHMARKS.md has the figures). Link
# it to the one target that makes the executable; its files then see the same definitions and
# flags as the instantiations.
add_library(maskrl_instances_for_users INTERFACE)
add_library(maskrl::instances ALIAS maskrl_instances_for_users)
set_target_properties(maskrl_instances_for_users PROPERTIES EXPORT_NAME instances)
target_link_libraries(maskrl_instances_for_users INTERFACE maskrl)
target_sources(maskrl_instances_for_users INTERFACE
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src/instances.cpp>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_DATADIR}/maskrl/instances.cpp>)
target_compile_definitions(maskrl_instances_for_users INTERFACE MASKRL_EXTERN_TEMPLATES)

# Optional dependencies are tried in a child CMake run first (cmake/MaskrlProbe.cmake): one that
# is missing, or installed but broken, turns its part off with one line; it never fails here.
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/MaskrlProbe.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/MaskrlOptional.cmake)

# maskrl_optional_target(NAME LIBRARIES <libs> DEFINITIONS <defs>): the INTERFACE target
# maskrl_NAME, exported as maskrl::NAME, that links the core and LIBRARIES and defines DEFINITIONS.
function(maskrl_optional_target name)
    cmake_parse_arguments(PARSE_ARGV 1 T "" "" "LIBRARIES;DEFINITIONS")
    add_library(maskrl_${name} INTERFACE)
    add_library(maskrl::${name} ALIAS maskrl_${name})
    set_target_properties(maskrl_${name} PROPERTIES EXPORT_NAME ${name})
    target_link_libraries(maskrl_${name} INTERFACE maskrl ${T_LIBRARIES})
    target_compile_definitions(maskrl_${name} INTERFACE ${T_DEFINITIONS})
endfunction()

# The optional oneDNN backend: the header-only core never needs it. oneDNN runs its products on
# OpenMP threads, whose count maskrl sets per product (so it links libgomp, not -fopenmp).
set(MASKRL_HAVE_DNNL OFF)
if(MASKRL_DNNL)
    maskrl_find_dnnl(MASKRL_HAVE_DNNL)
    if(MASKRL_HAVE_DNNL)
        maskrl_optional_target(dnnl LIBRARIES DNNL::dnnl gomp DEFINITIONS MASKRL_WITH_DNNL)
        message(STATUS "maskrl: oneDNN ${dnnl_VERSION} found: the bf16 backend (maskrl::dnnl) is built")
    endif()
endif()
# The optional MPI part (data-parallel training, maskrl/mpi.hpp): the core never needs it. Our
# tests run it under mpirun, so without mpirun (Debian: openmpi-bin) it is off here, while an
# installed maskrl only needs the library.
set(MASKRL_HAVE_MPI OFF)
if(MASKRL_MPI)
    maskrl_find_mpi(MASKRL_HAVE_MPI)
    if(MASKRL_HAVE_MPI AND NOT MPIEXEC_EXECUTABLE)
        message(STATUS "maskrl: MPI is installed without mpirun (apt-get install openmpi-bin): data-parallel training off")
        set(MASKRL_HAVE_MPI OFF)
    endif()
    if(MASKRL_HAVE_MPI)
        maskrl_optional_target(mpi LIBRARIES MPI::MPI_CXX DEFINITIONS MASKRL_WITH_MPI)
        message(STATUS "maskrl: MPI ${MPI_CXX_VERSION} found: data-parallel training (maskrl::mpi) is built")
    endif()
endif()

# The optional OpenBLAS products (maskrl/blas.hpp): Eigen's EIGEN_USE_BLAS in every file of a
# target that links maskrl::blas. The core never needs it.
set(MASKRL_HAVE_BLAS OFF)
if(MASKRL_BLAS)
    maskrl_find_openblas(MASKRL_HAVE_BLAS)
    if(MASKRL_HAVE_BLAS)
        maskrl_optional_target(blas LIBRARIES BLAS::BLAS DEFINITIONS EIGEN_USE_BLAS MASKRL_WITH_BLAS)
        message(STATUS "maskrl: OpenBLAS found: the network products go to OpenBLAS (maskrl::blas)")
    endif()
endif()

# The optional ODE model of the navigation robot (maskrl/envs/nav/ode_robot.hpp): the core and
# the kinematic simulator never need it.
set(MASKRL_HAVE_ODE OFF)
if(MASKRL_ODE)
    maskrl_find_ode(MASKRL_HAVE_ODE)
    if(MASKRL_HAVE_ODE)
        maskrl_optional_target(ode LIBRARIES ODE::ODE DEFINITIONS MASKRL_WITH_ODE)
        message(STATUS "maskrl: ODE ${ODE_VERSION} found: the ODE robot model (maskrl::ode) is built")
    endif()
endif()

# What our own programs and tests link: the core, plus the backends that are there.
# maskrl_programs_eigen is the same without OpenBLAS (maskrl-bench-eigen, for side-by-side runs).
add_library(maskrl_programs_eigen INTERFACE)
if(MASKRL_HAVE_DNNL)
    target_link_libraries(maskrl_programs_eigen INTERFACE maskrl_dnnl)
else()
    target_link_libraries(maskrl_programs_eigen INTERFACE maskrl)
endif()
add_library(maskrl_programs_backends INTERFACE)
target_link_libraries(maskrl_programs_backends INTERFACE maskrl_programs_eigen)
if(MASKRL_HAVE_BLAS)
    target_link_libraries(maskrl_programs_backends INTERFACE maskrl_blas)
endif()


# A build type of our own only when maskrl is the top-level project (never leaked into a parent).
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Our programs with several source files compile them in batches ("unity" builds): each batch
# parses Eigen once and instantiates the trainer once per environment type, which is where the
# build's time goes (docs/BENCHMARKS.md, "Build time"). -DMASKRL_UNITY=OFF builds file by file.
option(MASKRL_UNITY "Compile our multi-file programs in batches (faster builds)" ON)
function(maskrl_unity target batch)
    if(MASKRL_UNITY)
        set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${batch})
    endif()
endfunction()

# The instruction set of our own programs and tests (never of the INTERFACE target). One for
# every file of a binary: Eigen's alignment, and so its allocations, depend on it, so a binary
# that mixes -march=native and generic files frees memory the other kind allocated.
add_library(maskrl_arch_flags INTERFACE)
if(MASKRL_NATIVE)
    target_compile_options(maskrl_arch_flags INTERFACE -march=native)
endif()
# Flags for our own programs (examples, benchmarks), never for the INTERFACE target.
add_library(maskrl_program_flags INTERFACE)
target_compile_options(maskrl_program_flags INTERFACE $<$<CONFIG:Release>:-O3>)
target_link_libraries(maskrl_program_flags INTERFACE maskrl_arch_flags)
if(MASKRL_OPENMP)
    find_package(OpenMP COMPONENTS CXX)
    if(OpenMP_CXX_FOUND)
        target_link_libraries(maskrl_program_flags INTERFACE OpenMP::OpenMP_CXX)
    endif()
endif()

# The float networks compiled once (src/instances.cpp) for every program and test of ours that
# links maskrl_programs_core: the headers then declare them extern (MASKRL_EXTERN_TEMPLATES),
# which takes about a third off each file that trains (docs/BENCHMARKS.md, "Build time").
add_library(maskrl_instances STATIC EXCLUDE_FROM_ALL src/instances.cpp)
target_link_libraries(maskrl_instances PUBLIC maskrl_programs_backends maskrl_arch_flags
    PRIVATE maskrl_program_flags)
target_compile_definitions(maskrl_instances PUBLIC MASKRL_EXTERN_TEMPLATES)
if(MASKRL_SANITIZE)
    target_compile_options(maskrl_instances PRIVATE -fsanitize=address,undefined
        -fno-omit-frame-pointer -fno-sanitize-recover=all)
endif()
add_library(maskrl_programs_core INTERFACE)
target_link_libraries(maskrl_programs_core INTERFACE maskrl_instances)

if(MASKRL_BUILD_EXAMPLES)
    # found here so that the example's tests (tests/) see the imported targets too
    maskrl_require(CLI11 libcli11-dev)
    maskrl_require(nlohmann_json nlohmann-json3-dev)
    add_subdirectory(examples)
endif()
if(MASKRL_BUILD_TESTS)
    enable_testing()
    add_subdirectory(tests)
endif()
if(MASKRL_BUILD_BENCHMARKS)
    add_subdirectory(bench)
endif()
if(MASKRL_FUZZ)
    maskrl_require(nlohmann_json nlohmann-json3-dev)
    add_subdirectory(fuzz)
endif()

if(MASKRL_INSTALL)
    install(TARGETS maskrl maskrl_instances_for_users EXPORT maskrlTargets)
    if(MASKRL_HAVE_DNNL)
        install(TARGETS maskrl_dnnl EXPORT maskrlDnnlTargets)
        install(EXPORT maskrlDnnlTargets NAMESPACE maskrl::
            DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/maskrl)
    endif()
    if(MASKRL_HAVE_BLAS)
        install(TARGETS maskrl_blas EXPORT maskrlBlasTargets)
        install(EXPORT maskrlBlasTargets NAMESPACE maskrl::
            DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/maskrl)
    endif()
    if(MASKRL_HAVE_MPI)
        install(TARGETS maskrl_mpi EXPORT maskrlMpiTargets)
        install(EXPORT maskrlMpiTargets NAMESPACE maskrl::
            DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/maskrl)
    endif()
    if(MASKRL_HAVE_ODE)
        install(TARGETS maskrl_ode EXPORT maskrlOdeTargets)
        install(EXPORT maskrlOdeTargets NAMESPACE maskrl::
            DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/maskrl)
    endif()
    install(DIRECTORY include/maskrl DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
    # the float networks' explicit instantiations, for programs that compile them once
    install(FILES src/instances.cpp DESTINATION ${CMAKE_INSTALL_DATADIR}/maskrl)
    set(MASKRL_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/cmake/maskrl)
    install(EXPORT maskrlTargets NAMESPACE maskrl:: DESTINATION ${MASKRL_CMAKE_DIR})
    configure_package_config_file(cmake/maskrlConfig.cmake.in
        ${CMAKE_CURRENT_BINARY_DIR}/maskrlConfig.cmake INSTALL_DESTINATION ${MASKRL_CMAKE_DIR})
    write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/maskrlConfigVersion.cmake
        COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
    install(FILES ${CMAKE_CURRENT_BINARY_DIR}/maskrlConfig.cmake
        ${CMAKE_CURRENT_BINARY_DIR}/maskrlConfigVersion.cmake cmake/MaskrlProbe.cmake
        cmake/MaskrlOptional.cmake cmake/FindODE.cmake DESTINATION ${MASKRL_CMAKE_DIR})
endif()
