add_executable(maskrl-demo demo/masked_grid.cpp)
target_link_libraries(maskrl-demo PRIVATE maskrl_programs_core maskrl_program_flags)

# maskrl-othello: Maskable PPO on Othello (65 actions) against random and greedy opponents.
add_executable(maskrl-othello othello/main.cpp)
target_link_libraries(maskrl-othello PRIVATE maskrl_programs_core maskrl_program_flags CLI11::CLI11)

# maskrl-nav-core: the training loop, compiled once (nav/train_mlp.cpp instantiates Ppo<NavEnv>,
# nav/train_gru.cpp RecurrentPpo<NavEnv>: two files that build side by side); maskrl-nav and the
# example's tests link it instead of compiling it.
add_library(maskrl-nav-core STATIC nav/train.cpp nav/train_mlp.cpp nav/train_gru.cpp)
target_include_directories(maskrl-nav-core PUBLIC nav)
target_link_libraries(maskrl-nav-core PUBLIC maskrl_programs_core nlohmann_json::nlohmann_json
    PRIVATE maskrl_program_flags)
# `--physics ode` where the ODE model is built (every file of the example sees the same options)
if(MASKRL_HAVE_ODE)
    target_link_libraries(maskrl-nav-core PUBLIC maskrl_ode)
endif()

# maskrl-nav: main.cpp wires up one file per subcommand (nav/commands/).
add_executable(maskrl-nav nav/main.cpp nav/commands/train.cpp nav/commands/eval.cpp
    nav/commands/render.cpp nav/commands/export.cpp nav/commands/search.cpp)
target_include_directories(maskrl-nav PRIVATE nav)
maskrl_unity(maskrl-nav 3)
target_link_libraries(maskrl-nav PRIVATE maskrl-nav-core maskrl_program_flags CLI11::CLI11)
target_compile_definitions(maskrl-nav PRIVATE MASKRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# `mpirun -np K maskrl-nav train ...` trains one agent with K processes where MPI is there
if(MASKRL_HAVE_MPI)
    target_link_libraries(maskrl-nav PRIVATE maskrl_mpi)
endif()

# maskrl-harvest: the four regimes of Huang and Ontanon's masking study on the harvest task.
add_executable(maskrl-harvest harvest/main.cpp harvest/train.cpp harvest/export.cpp)
target_link_libraries(maskrl-harvest PRIVATE maskrl_programs_core maskrl_program_flags
    CLI11::CLI11 nlohmann_json::nlohmann_json)
