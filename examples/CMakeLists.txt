add_executable(maskrl-demo demo/masked_grid.cpp)
target_link_libraries(maskrl-demo PRIVATE maskrl::maskrl maskrl_program_flags)
