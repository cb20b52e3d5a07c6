maskrl_require(Catch2 catch2 2)
file(GLOB MASKRL_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench-*.cpp)
add_executable(maskrl-bench main.cpp ${MASKRL_BENCH_SOURCES})
target_link_libraries(maskrl-bench PRIVATE maskrl_programs_core maskrl_program_flags Catch2::Catch2)
