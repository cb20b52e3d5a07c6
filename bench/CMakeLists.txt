maskrl_require(Catch2 catch2 2)
file(GLOB MASKRL_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench-*.cpp)
add_executable(maskrl-bench main.cpp ${MASKRL_BENCH_SOURCES})
maskrl_unity(maskrl-bench 4)
target_link_libraries(maskrl-bench PRIVATE maskrl_programs_core maskrl_program_flags Catch2::Catch2)
# The same benchmarks on Eigen's own kernels, where maskrl-bench uses OpenBLAS: EIGEN_USE_BLAS is
# one choice per program, so the two backends are two programs, run side by side
# (scripts/bench-report.py --bench-eigen).
if(MASKRL_HAVE_BLAS)
    add_executable(maskrl-bench-eigen main.cpp ${MASKRL_BENCH_SOURCES})
    maskrl_unity(maskrl-bench-eigen 4)
    target_link_libraries(maskrl-bench-eigen PRIVATE maskrl_programs_eigen maskrl_program_flags
        Catch2::Catch2)
endif()

# The exported C policies of the shipped agent (tests/CMakeLists.txt generates them): the time
# per decision on this CPU, in a program of its own so that maskrl-bench needs no C export.
if(TARGET maskrl-exported-c)
    add_executable(maskrl-bench-export main.cpp export/bench-export-c.cpp)
    target_link_libraries(maskrl-bench-export PRIVATE maskrl_programs_core maskrl_program_flags
        Catch2::Catch2 maskrl-exported-c)
endif()
if(TARGET maskrl-bench-export)
    target_compile_definitions(maskrl-bench-export PRIVATE MASKRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    target_include_directories(maskrl-bench-export PRIVATE ${CMAKE_BINARY_DIR}/tests/export-c-small)
endif()

# Parameter hashes after training small cases on every update path; a refactor of the trainer
# must print the same lines as the tree before it (scripts/trainer-hashes.sh).
add_executable(maskrl-trainer-hashes trainer_hashes.cpp)
target_link_libraries(maskrl-trainer-hashes PRIVATE maskrl_programs_core maskrl_program_flags)
