maskrl_require(doctest doctest-dev)
include(${doctest_DIR}/doctest.cmake)

# The tests' own files compile at -O1 in a Release build (MASKRL_TEST_OPTIMIZATION): what they
# spend their time in is compiled at -O3 elsewhere (the networks and PPO's learner in
# maskrl_instances, the training loop in maskrl-nav-core), so -O1 costs their run little and
# takes about a quarter off each of their compile steps, the larger half of the test command's
# build (docs/BENCHMARKS.md, "Build time").
set(MASKRL_TEST_OPTIMIZATION -O1 CACHE STRING
    "Optimisation of the test programs' own files in a Release build")
option(MASKRL_TEST_PCH "Precompile the library's headers once for the test programs" ON)
function(maskrl_test_optimization target)
    target_compile_options(${target} PRIVATE $<$<CONFIG:Release>:${MASKRL_TEST_OPTIMIZATION}>)
endfunction()

# Warnings for every test program; designated initialisers that leave fields at their
# defaults are the intended way to configure (PpoConfig), and g++ warns about them under
# -Wextra.
function(maskrl_test_warnings target)
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic
        -Wno-missing-field-initializers)
    # g++ 12.2 (Debian 12's) flags its own AVX-512 intrinsics (the self-initialised `__Y` of
    # _mm512_undefined_*, GCC bug 105593) wherever Eigen inlines them: some 300 warnings under
    # -march=native on an AVX-512 CPU. Later releases fixed it, so only g++ before 13 loses
    # these two warnings in the tests.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
        target_compile_options(${target} PRIVATE -Wno-uninitialized -Wno-maybe-uninitialized)
    endif()
endfunction()

function(maskrl_test_program target)
    target_link_libraries(${target} PRIVATE maskrl_programs_core doctest::doctest)
    maskrl_test_warnings(${target})
    maskrl_test_optimization(${target})
    # the library's headers (maskrl.hpp) parsed once for all the test programs, which share
    # their flags: the first one precompiles them, the others reuse its file (-Winvalid-pch
    # says so in the build log where a target's flags made it unusable and the headers were
    # parsed after all)
    if(MASKRL_TEST_PCH)
        if(target STREQUAL "maskrl-core-tests")
            target_precompile_headers(${target} PRIVATE <maskrl/maskrl.hpp>)
        else()
            target_precompile_headers(${target} REUSE_FROM maskrl-core-tests)
        endif()
        target_compile_options(${target} PRIVATE -Winvalid-pch)
    endif()
    if(MASKRL_SANITIZE)
        target_compile_options(${target} PRIVATE -fsanitize=address,undefined
            -fno-omit-frame-pointer -fno-sanitize-recover=all)
        target_link_options(${target} PRIVATE -fsanitize=address,undefined)
    endif()
endfunction()

# One binary per part, one file per topic (unit-<topic>.cpp) sharing one doctest main; every
# doctest case is its own ctest test (so `ctest -R adam` runs the Adam cases).
#  - core/: the generic library (environment concept, masks, VecEnv, networks, PPO, ...);
#  - nav/: the navigation environment under include/maskrl/envs/nav/;
#  - nav-example/: the maskrl-nav application (settings, training, evaluation, search, SVG).
file(GLOB MASKRL_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/unit-*.cpp)
add_executable(maskrl-core-tests main.cpp ${MASKRL_CORE_TESTS})
maskrl_test_program(maskrl-core-tests)
maskrl_unity(maskrl-core-tests 6)
# counts malloc calls for the allocation test (tests/count_allocations.hpp)
target_link_options(maskrl-core-tests PRIVATE -Wl,--wrap=malloc)
# Every doctest program's cases, one ctest each. A case that cannot run here (bf16 without
# AVX-512 BF16 or AMX, or its refusal where bf16 is there) says "skipped: <why>" and counts as
# skipped. A ctest entry that ran no case, or a case that asserted nothing, fails: doctest exits
# 0 when its --test-case filter matches nothing, so a case whose name CMake's list splits (a
# ';' in it) would otherwise pass without running, as 14 once did.
set(MASKRL_DOCTEST_PROPERTIES SKIP_REGULAR_EXPRESSION "MESSAGE: skipped: "
    FAIL_REGULAR_EXPRESSION "(test cases|assertions): +0 [|]")
doctest_discover_tests(maskrl-core-tests TEST_PREFIX "core/"
    PROPERTIES ${MASKRL_DOCTEST_PROPERTIES})

file(GLOB MASKRL_NAV_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/nav/unit-*.cpp)
add_executable(maskrl-env-tests main.cpp ${MASKRL_NAV_TESTS})
maskrl_test_program(maskrl-env-tests)
maskrl_unity(maskrl-env-tests 9)
# counts malloc calls for the allocation test (tests/count_allocations.hpp)
target_link_options(maskrl-env-tests PRIVATE -Wl,--wrap=malloc)
target_compile_definitions(maskrl-env-tests PRIVATE
    MASKRL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/nav/data")
doctest_discover_tests(maskrl-env-tests TEST_PREFIX "nav/"
    PROPERTIES ${MASKRL_DOCTEST_PROPERTIES})

# The harvest task (include/maskrl/envs/harvest.hpp) and the masking regimes of Huang and
# Ontanon's study, in a program of their own (harvest/): one small file to build beside the
# core tests' large one.
file(GLOB MASKRL_HARVEST_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/harvest/unit-*.cpp)
add_executable(maskrl-harvest-tests main.cpp ${MASKRL_HARVEST_TESTS})
maskrl_test_program(maskrl-harvest-tests)
# counts malloc calls for the allocation test (tests/count_allocations.hpp)
target_link_options(maskrl-harvest-tests PRIVATE -Wl,--wrap=malloc)
doctest_discover_tests(maskrl-harvest-tests TEST_PREFIX "harvest/"
    PROPERTIES ${MASKRL_DOCTEST_PROPERTIES})

# Compile-fail tests: a mask declared almost right must stop compilation with a message that
# names the mistake and the accepted forms for the environment's kind
# (tests/compile-fail/mask-mistakes.cpp); MISTAKE 0 and 100 on are correct declarations and must
# compile. Each entry: number|name|what the message says|kind (compile-time or run-time).
get_target_property(MASKRL_EIGEN_INCLUDES Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
list(TRANSFORM MASKRL_EIGEN_INCLUDES PREPEND -I)
set(MASKRL_SYNTAX_CHECK ${CMAKE_CXX_COMPILER} -std=c++20 -fsyntax-only
    -I${PROJECT_SOURCE_DIR}/include ${MASKRL_EIGEN_INCLUDES}
    ${CMAKE_CURRENT_SOURCE_DIR}/compile-fail/mask-mistakes.cpp)
set(MASKRL_MASK_MISTAKES
    "1|sb3-contrib-name|has action_masks \\(sb3-contrib's name\\)|compile-time"
    "2|not-const|action_mask\\(\\) is not const|compile-time"
    "3|array-of-bool|does not return maskrl::Mask<action_count>|compile-time"
    "4|vector-of-bool|does not return maskrl::Mask<action_count>|compile-time"
    "5|mask-of-another-size|does not return maskrl::Mask<action_count>|compile-time"
    "6|get-action-mask|has get_action_mask|compile-time"
    "7|declared-but-missing|says has_action_mask = true but has no accepted|compile-time"
    "8|overload-set|is overloaded and no overload is an accepted form|compile-time"
    "9|member-template|is a member template|compile-time"
    "10|per-action-query|takes arguments, a compile-time mask takes none|compile-time"
    "11|data-member|is not a member function \\(a data member\\?\\)|compile-time"
    "12|misspelt-name|has no accepted action_mask \\(a misspelt name\\?\\)|compile-time"
    "13|non-const-twin|has overloads beside the accepted one|compile-time"
    "14|free-function|a free function action_mask\\(env, ...\\) is never read|compile-time"
    "20|run-time-overloads|is overloaded and no overload is an accepted form|run-time"
    "21|run-time-sb3-contrib-name|has action_masks \\(sb3-contrib's name\\)|run-time"
    "22|run-time-not-const|action_mask is not const|run-time"
    "23|run-time-compile-time-form|takes other parameters than an accepted form|run-time"
    "24|run-time-member-template|is a member template|run-time"
    "25|run-time-returns-bool|does not return void|run-time"
    "26|run-time-size-t-component|takes other parameters than an accepted form|run-time"
    "27|run-time-misspelt-name|says has_action_mask = true but has no accepted action_mask|run-time"
    "28|run-time-extra-arity|has overloads beside the accepted one|run-time"
    "29|run-time-free-function|a free function action_mask\\(env, ...\\) is never read|run-time")
foreach(mistake IN LISTS MASKRL_MASK_MISTAKES)
    string(REPLACE "|" ";" parts "${mistake}")
    list(GET parts 0 number)
    list(GET parts 1 name)
    list(GET parts 2 message)
    list(GET parts 3 kind)
    add_test(NAME compile-fail/mask-${name} COMMAND ${MASKRL_SYNTAX_CHECK} -DMISTAKE=${number}
        COMMAND_EXPAND_LISTS)
    # the message names the mistake, then the accepted forms of the environment's kind
    set_tests_properties(compile-fail/mask-${name} PROPERTIES
        PASS_REGULAR_EXPRESSION "${message}; a ${kind} environment declares exactly")
endforeach()
foreach(correct "0|correct" "100|declared-absent" "101|const-reference" "102|noexcept"
        "103|inherited" "120|run-time-flat" "121|run-time-conditional")
    string(REPLACE "|" ";" parts "${correct}")
    list(GET parts 0 number)
    list(GET parts 1 name)
    add_test(NAME compile-fail/mask-${name}-compiles COMMAND ${MASKRL_SYNTAX_CHECK}
        -DMISTAKE=${number} COMMAND_EXPAND_LISTS)
endforeach()
# the same check where a user meets it, with Eigen: VecEnv refuses an overload set
add_test(NAME compile-fail/mask-overload-set-through-vec-env COMMAND ${MASKRL_SYNTAX_CHECK}
    -DMISTAKE=8 -DTHROUGH_VEC_ENV COMMAND_EXPAND_LISTS)
set_tests_properties(compile-fail/mask-overload-set-through-vec-env PROPERTIES
    PASS_REGULAR_EXPRESSION "is overloaded and no overload is an accepted form")
add_test(NAME compile-fail/mask-correct-through-vec-env-compiles COMMAND ${MASKRL_SYNTAX_CHECK}
    -DMISTAKE=0 -DTHROUGH_VEC_ENV COMMAND_EXPAND_LISTS)

# A grid observation declared almost right (tests/compile-fail/grid-mistakes.cpp): MISTAKE 0 to
# 2 compile, 10 on must name the accepted forms.
set(MASKRL_GRID_CHECK ${CMAKE_CXX_COMPILER} -std=c++20 -fsyntax-only
    -I${PROJECT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/compile-fail/grid-mistakes.cpp)
foreach(correct "0|static-member" "1|const-function" "2|static-function")
    string(REPLACE "|" ";" parts "${correct}")
    list(GET parts 0 number)
    list(GET parts 1 name)
    add_test(NAME compile-fail/grid-${name}-compiles COMMAND ${MASKRL_GRID_CHECK}
        -DMISTAKE=${number} COMMAND_EXPAND_LISTS)
endforeach()
foreach(mistake "10|array" "11|not-const" "12|array-function")
    string(REPLACE "|" ";" parts "${mistake}")
    list(GET parts 0 number)
    list(GET parts 1 name)
    add_test(NAME compile-fail/grid-${name} COMMAND ${MASKRL_GRID_CHECK} -DMISTAKE=${number}
        COMMAND_EXPAND_LISTS)
    set_tests_properties(compile-fail/grid-${name} PROPERTIES
        PASS_REGULAR_EXPRESSION "observation_shape is in no accepted form: declare")
endforeach()

# The headers through a second compiler (clang beside g++, g++ beside clang), where one is
# installed: tests/portability/trainers.cpp instantiates both trainers, a conv environment,
# evaluation and the checkpoint functions, with -fsyntax-only (some 10 s).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    find_program(MASKRL_SECOND_CXX NAMES clang++ clang++-14 clang++-15 clang++-16)
else()
    find_program(MASKRL_SECOND_CXX NAMES g++ g++-12)
endif()
if(MASKRL_SECOND_CXX)
    add_test(NAME portability/trainers-second-compiler COMMAND ${MASKRL_SECOND_CXX} -std=c++20
        -fsyntax-only -I${PROJECT_SOURCE_DIR}/include ${MASKRL_EIGEN_INCLUDES}
        ${CMAKE_CURRENT_SOURCE_DIR}/portability/trainers.cpp COMMAND_EXPAND_LISTS)
else()
    message(STATUS "maskrl: no second C++ compiler found; the portability test is off")
endif()

# The NaN and infinity guards in a user's program built with -ffast-math: the library's code is
# compiled in this file, under that flag (so not through maskrl_instances, nor the precompiled
# headers, which are built without it).
add_executable(maskrl-fast-math-tests main.cpp portability/fast-math.cpp)
target_link_libraries(maskrl-fast-math-tests PRIVATE maskrl_programs_eigen maskrl_arch_flags
    doctest::doctest)
target_compile_options(maskrl-fast-math-tests PRIVATE -ffast-math)
maskrl_test_warnings(maskrl-fast-math-tests)
maskrl_test_optimization(maskrl-fast-math-tests)
doctest_discover_tests(maskrl-fast-math-tests TEST_PREFIX "portability/"
    PROPERTIES ${MASKRL_DOCTEST_PROPERTIES})

# The packaging itself: an outside project consumes maskrl three ways.
foreach(via subdirectory fetchcontent package)
    add_test(NAME maskrl-packaging-${via}
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/packaging/run.sh ${PROJECT_SOURCE_DIR}
                ${CMAKE_CURRENT_BINARY_DIR}/packaging-${via} ${via})
    # the slowest tests (they configure and build projects of their own) start first
    set_tests_properties(maskrl-packaging-${via} PROPERTIES COST 1000)
endforeach()

# A oneDNN whose package config is broken turns the backend off, in our configure and a consumer's.
add_test(NAME maskrl-packaging-broken-dnnl
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/packaging/broken-dnnl.sh ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/broken-dnnl)
set_tests_properties(maskrl-packaging-broken-dnnl PROPERTIES COST 500)
# An ODE that is installed but broken turns the ODE model off, in our configure and a consumer's.
add_test(NAME maskrl-packaging-broken-ode
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/packaging/broken-ode.sh ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/broken-ode)
set_tests_properties(maskrl-packaging-broken-ode PROPERTIES COST 500)

# The ODE robot model and the contact scenarios in both models (nav-ode/), where ODE is built;
# maskrl-contact-table prints the measurements of docs/nav-env.md (not a test: it takes a while).
if(MASKRL_HAVE_ODE)
    add_executable(maskrl-ode-tests main.cpp nav-ode/unit-ode.cpp)
    maskrl_test_program(maskrl-ode-tests)
    target_link_libraries(maskrl-ode-tests PRIVATE maskrl_ode)
    doctest_discover_tests(maskrl-ode-tests TEST_PREFIX "nav-ode/"
        PROPERTIES ${MASKRL_DOCTEST_PROPERTIES})
    add_executable(maskrl-contact-table nav-ode/contact_table.cpp)
    target_link_libraries(maskrl-contact-table PRIVATE maskrl_ode maskrl_program_flags)
endif()

# scripts/check-setup.sh names a package that a build used and setup.sh does not install.
add_test(NAME check-setup-names-missing-package
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/setup/check-setup-test.sh ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/check-setup)
set_tests_properties(check-setup-names-missing-package PROPERTIES SKIP_RETURN_CODE 77)

# docs/CONCEPTS.md's header table names each header's own includes, and every header.
add_test(NAME docs/header-table
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/docs/header-table.sh ${PROJECT_SOURCE_DIR})

# Every relative link between the Markdown files names a file that exists and, with #anchor, a
# heading of that file (a Python script; without a Python 3 interpreter the test is left out).
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
    add_test(NAME docs/links
        COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/docs/links.py ${PROJECT_SOURCE_DIR})
    # scripts/harvest-summary.py, the harvest comparison's table and charts, on stored runs and
    # on damaged copies of them
    add_test(NAME harvest/summary
        COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/harvest/summary.py
                ${PROJECT_SOURCE_DIR})
else()
    message(STATUS "maskrl: no Python 3 interpreter: the docs/links and harvest/summary tests "
                   "are left out")
endif()

# The maskrl-nav example: its parts and its command line.
if(MASKRL_BUILD_EXAMPLES)
    file(GLOB MASKRL_EXAMPLE_TESTS CONFIGURE_DEPENDS
        ${CMAKE_CURRENT_SOURCE_DIR}/nav-example/unit-*.cpp)
    add_executable(maskrl-nav-tests main.cpp ${MASKRL_EXAMPLE_TESTS})
    maskrl_test_program(maskrl-nav-tests)
    maskrl_unity(maskrl-nav-tests 4)
    # the training loop comes compiled (maskrl-nav-core, with the program's flags)
    target_link_libraries(maskrl-nav-tests PRIVATE maskrl-nav-core)
    target_compile_definitions(maskrl-nav-tests PRIVATE
        MASKRL_MODELS_DIR="${PROJECT_SOURCE_DIR}/models"
        MASKRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    doctest_discover_tests(maskrl-nav-tests TEST_PREFIX "example/"
        PROPERTIES ${MASKRL_DOCTEST_PROPERTIES})
    # maskrl-harvest: short runs write result.json, curve.svg and agent.mrl, export writes C99;
    # bad flags and files are named (a nav agent stands for a checkpoint of another program)
    add_test(NAME maskrl-harvest-cli
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/harvest-cli.sh $<TARGET_FILE:maskrl-harvest>
                ${CMAKE_CURRENT_BINARY_DIR}/harvest-cli ${PROJECT_SOURCE_DIR}/models/nav-small64.mrl)
    add_test(NAME maskrl-nav-cli
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nav-cli.sh $<TARGET_FILE:maskrl-nav>
                ${CMAKE_CURRENT_BINARY_DIR}/nav-cli)
    set_tests_properties(maskrl-nav-cli PROPERTIES COST 300)
    # a crafted agent, hard links, outputs checked first, strict flags, mixed runs,
    # SIGINT and SIGTERM
    add_test(NAME maskrl-nav-reliability
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nav-reliability.sh $<TARGET_FILE:maskrl-nav>
                ${CMAKE_CURRENT_BINARY_DIR}/nav-reliability)
    set_tests_properties(maskrl-nav-reliability PROPERTIES COST 100)
    # --physics: an unknown model is refused by name; where ODE is built, the shipped agent
    # drives one evaluation map on it (render writes the SVG, its title names the physics).
    add_test(NAME maskrl-nav-physics-unknown
        COMMAND maskrl-nav render --set 0 --seed 1 --physics bullet
                --out ${CMAKE_CURRENT_BINARY_DIR}/physics-unknown.svg)
    set_tests_properties(maskrl-nav-physics-unknown PROPERTIES
        PASS_REGULAR_EXPRESSION "--physics: 'bullet' is not kinematic or ode")
    # The docs quote the programs' command lines: each subcommand and --option must exist.
    if(Python3_Interpreter_FOUND)
        add_test(NAME docs/commands
            COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/docs/commands.py
                    ${PROJECT_SOURCE_DIR} $<TARGET_FILE:maskrl-nav> $<TARGET_FILE:maskrl-harvest>)
    endif()
    if(MASKRL_HAVE_ODE)
        add_test(NAME maskrl-nav-physics-ode
            COMMAND maskrl-nav render --set 1 --index 0 --seed 20261212 --physics ode --force
                    --agent ${PROJECT_SOURCE_DIR}/models/nav-advanced.mrl
                    --out ${CMAKE_CURRENT_BINARY_DIR}/physics-ode.svg)
        set_tests_properties(maskrl-nav-physics-ode PROPERTIES
            PASS_REGULAR_EXPRESSION "wrote .*physics-ode.svg")
    endif()

    # The C export (docs/DEPLOY.md): the shipped agent exported at build time by maskrl-nav,
    # compiled as strict C99, and checked against the library.
    enable_language(C)
    set(MASKRL_EXPORT_DIR ${CMAKE_CURRENT_BINARY_DIR}/export-c)
    set(MASKRL_EXPORTED_C ${MASKRL_EXPORT_DIR}/nav_policy.c ${MASKRL_EXPORT_DIR}/nav_policy_q8.c
        ${MASKRL_EXPORT_DIR}/nav_robot.c)
    # the small agent (actor 64 x 64) too; its nav_robot.{h,c} (a decision every 4 steps) stay
    # in their own folder, unused here
    set(MASKRL_SMALL_DIR ${CMAKE_CURRENT_BINARY_DIR}/export-c-small)
    set(MASKRL_SMALL_C ${MASKRL_SMALL_DIR}/nav_small.c ${MASKRL_SMALL_DIR}/nav_small_q8.c)
    add_custom_command(OUTPUT ${MASKRL_SMALL_C}
        COMMAND maskrl-nav export --agent ${PROJECT_SOURCE_DIR}/models/nav-small64.mrl
                --format c --prefix nav_small --out ${MASKRL_SMALL_DIR} --force
        COMMAND maskrl-nav export --agent ${PROJECT_SOURCE_DIR}/models/nav-small64.mrl
                --format c --weights int8 --prefix nav_small_q8 --out ${MASKRL_SMALL_DIR} --force
        DEPENDS maskrl-nav ${PROJECT_SOURCE_DIR}/models/nav-small64.mrl
        COMMENT "maskrl-nav export --format c (float32 and int8) of the small agent")
    add_custom_command(OUTPUT ${MASKRL_EXPORTED_C}
        COMMAND maskrl-nav export --agent ${PROJECT_SOURCE_DIR}/models/nav-advanced.mrl
                --format c --out ${MASKRL_EXPORT_DIR} --force
        COMMAND maskrl-nav export --agent ${PROJECT_SOURCE_DIR}/models/nav-advanced.mrl
                --format c --weights int8 --prefix nav_policy_q8 --out ${MASKRL_EXPORT_DIR}
                --force
        DEPENDS maskrl-nav ${PROJECT_SOURCE_DIR}/models/nav-advanced.mrl
        COMMENT "maskrl-nav export --format c (float32 and int8) of the shipped agent")
    # a GRU policy trained on the cue corridor, exported by the library directly
    add_executable(maskrl-export-cue export/cue_gen.cpp)
    maskrl_test_optimization(maskrl-export-cue)
    target_link_libraries(maskrl-export-cue PRIVATE maskrl_programs_core)
    set(MASKRL_CUE_DIR ${CMAKE_CURRENT_BINARY_DIR}/export-c-cue)
    set(MASKRL_CUE_C ${MASKRL_CUE_DIR}/cue_gru.c ${MASKRL_CUE_DIR}/cue_gru_q8.c)
    add_custom_command(OUTPUT ${MASKRL_CUE_C} ${MASKRL_CUE_DIR}/cue_gru.mrl
        COMMAND maskrl-export-cue ${MASKRL_CUE_DIR}
        DEPENDS maskrl-export-cue
        COMMENT "a GRU policy of the cue corridor, exported to C")
    # conv policies (the harvest study's 10x10 and 24x24 networks, random weights, normalised
    # observations) and three small ones (a pool of an odd grid last, one dense layer, a GRU;
    # normalised observations), exported by the library directly
    add_executable(maskrl-export-grid export/grid_gen.cpp)
    maskrl_test_optimization(maskrl-export-grid)
    target_link_libraries(maskrl-export-grid PRIVATE maskrl_programs_core)
    set(MASKRL_GRID_DIR ${CMAKE_CURRENT_BINARY_DIR}/export-c-grid)
    set(MASKRL_GRID_C ${MASKRL_GRID_DIR}/grid10.c ${MASKRL_GRID_DIR}/grid10_q8.c
        ${MASKRL_GRID_DIR}/grid24.c ${MASKRL_GRID_DIR}/grid24_q8.c ${MASKRL_GRID_DIR}/odd_pool.c
        ${MASKRL_GRID_DIR}/odd_pool_q8.c ${MASKRL_GRID_DIR}/single_layer.c
        ${MASKRL_GRID_DIR}/single_raw.c ${MASKRL_GRID_DIR}/relu_raw_q8.c
        ${MASKRL_GRID_DIR}/gru_normalized.c)
    add_custom_command(OUTPUT ${MASKRL_GRID_C}
        COMMAND maskrl-export-grid ${MASKRL_GRID_DIR}
        DEPENDS maskrl-export-grid
        COMMENT "conv policies of the harvest maps, exported to C")
    add_library(maskrl-exported-c STATIC ${MASKRL_EXPORTED_C} ${MASKRL_SMALL_C} ${MASKRL_CUE_C}
        ${MASKRL_GRID_C})
    set_target_properties(maskrl-exported-c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
        C_EXTENSIONS OFF)
    target_compile_options(maskrl-exported-c PRIVATE -Wall -Wextra -Werror -pedantic)
    # three of the files as a controller's -ffast-math build would compile their NaN checks:
    # under -ffinite-math-only gcc folds isfinite to 1 (the checks of files before the bit
    # test); arithmetic on finite values is unchanged, so the comparisons with the library
    # still hold to the bit
    set_source_files_properties(${MASKRL_EXPORT_DIR}/nav_policy.c ${MASKRL_GRID_DIR}/single_raw.c
        ${MASKRL_GRID_DIR}/relu_raw_q8.c PROPERTIES COMPILE_OPTIONS -ffinite-math-only)
    target_include_directories(maskrl-exported-c PUBLIC ${MASKRL_EXPORT_DIR})
    target_include_directories(maskrl-exported-c PRIVATE ${MASKRL_SMALL_DIR} ${MASKRL_CUE_DIR}
        ${MASKRL_GRID_DIR})
    target_link_libraries(maskrl-exported-c PUBLIC m)
    add_executable(maskrl-export-tests main.cpp export/unit-export-c.cpp)
    maskrl_test_program(maskrl-export-tests)
    maskrl_unity(maskrl-export-tests 2)
    target_include_directories(maskrl-export-tests PRIVATE ${PROJECT_SOURCE_DIR}/examples/nav
        ${MASKRL_SMALL_DIR} ${MASKRL_CUE_DIR} ${MASKRL_GRID_DIR})
    target_compile_definitions(maskrl-export-tests PRIVATE
        MASKRL_CUE_POLICY="${MASKRL_CUE_DIR}/cue_gru.mrl")
    target_link_libraries(maskrl-export-tests PRIVATE maskrl-exported-c
        nlohmann_json::nlohmann_json)
    target_compile_definitions(maskrl-export-tests PRIVATE
        MASKRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
        MASKRL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/nav/data")
    doctest_discover_tests(maskrl-export-tests TEST_PREFIX "export/"
        PROPERTIES ${MASKRL_DOCTEST_PROPERTIES})
    # the 600-map protocol driven by the exported C policies (a measurement, not a test; a
    # smoke run of 2 maps per set is)
    add_executable(maskrl-export-protocol export/protocol.cpp)
    maskrl_test_optimization(maskrl-export-protocol)
    target_include_directories(maskrl-export-protocol PRIVATE ${PROJECT_SOURCE_DIR}/examples/nav)
    target_link_libraries(maskrl-export-protocol PRIVATE maskrl_programs_core maskrl-exported-c
        nlohmann_json::nlohmann_json)
    target_compile_definitions(maskrl-export-protocol PRIVATE
        MASKRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    target_include_directories(maskrl-export-protocol PRIVATE ${MASKRL_SMALL_DIR})
    add_test(NAME export/protocol-smoke COMMAND maskrl-export-protocol 1)
    # a Cortex-M4F build of the exported files, where Debian's gcc-arm-none-eabi is installed
    # (and its newlib: a bare program must link)
    find_program(MASKRL_ARM_GCC arm-none-eabi-gcc)
    set(MASKRL_ARM_USABLE OFF)
    if(MASKRL_ARM_GCC)
        set(probe ${CMAKE_CURRENT_BINARY_DIR}/arm-probe)
        file(WRITE ${probe}.c "#include <math.h>\nint main(void) { return (int)sqrtf(4.0f); }\n")
        execute_process(COMMAND ${MASKRL_ARM_GCC} -mcpu=cortex-m4 -mthumb -mfloat-abi=hard
            -mfpu=fpv4-sp-d16 --specs=nosys.specs ${probe}.c -lm -o ${probe}.elf
            RESULT_VARIABLE arm_rc OUTPUT_QUIET ERROR_QUIET)
        if(arm_rc EQUAL 0)
            set(MASKRL_ARM_USABLE ON)
        else()
            message(STATUS "maskrl: arm-none-eabi-gcc cannot link a program (apt-get install libnewlib-arm-none-eabi): the Cortex-M4 build test off")
        endif()
    else()
        message(STATUS "maskrl: arm-none-eabi-gcc not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi): the Cortex-M4 build test off")
    endif()
    if(MASKRL_ARM_USABLE)
        add_test(NAME export/cortex-m4-build
            COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/export/cortex-m4.sh ${MASKRL_ARM_GCC}
                    ${MASKRL_EXPORT_DIR} ${CMAKE_CURRENT_BINARY_DIR}/export-m4)
    endif()
endif()

# The soak program (not a ctest test; scripts/soak.sh builds and runs it, under the sanitizers;
# `--target maskrl-soak` builds it, as .ci/run does).
add_executable(maskrl-soak EXCLUDE_FROM_ALL soak/soak.cpp)
target_link_libraries(maskrl-soak PRIVATE maskrl::maskrl)
target_compile_options(maskrl-soak PRIVATE -Wall -Wextra -Wno-missing-field-initializers
    $<$<CONFIG:Release>:-O2>)
if(MASKRL_SANITIZE)
    target_compile_options(maskrl-soak PRIVATE -fsanitize=address,undefined
        -fno-omit-frame-pointer -fno-sanitize-recover=all)
    target_link_options(maskrl-soak PRIVATE -fsanitize=address,undefined)
endif()

# Data-parallel training over MPI (where maskrl::mpi is built): the equivalence of 2 ranks and one
# process of 2 shards, checksums and checkpoints (tests/mpi/unit-mpi.cpp), and maskrl-nav under
# mpirun (tests/mpi/nav-mpi.sh: resume, a failing rank, rank counts).
if(MASKRL_HAVE_MPI)
    add_executable(maskrl-mpi-tests mpi/main.cpp mpi/unit-mpi.cpp)
    maskrl_test_program(maskrl-mpi-tests)
    maskrl_unity(maskrl-mpi-tests 2)
    target_link_libraries(maskrl-mpi-tests PRIVATE maskrl_mpi)
    add_test(NAME mpi/equivalence-2-ranks
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/run.sh 2 $<TARGET_FILE:maskrl-mpi-tests>)
    add_test(NAME mpi/equivalence-3-ranks
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/run.sh 3 $<TARGET_FILE:maskrl-mpi-tests>)
    if(MASKRL_BUILD_EXAMPLES)
        add_test(NAME mpi/nav-train
            COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/nav-mpi.sh $<TARGET_FILE:maskrl-nav>
                    ${CMAKE_CURRENT_BINARY_DIR}/nav-mpi)
    endif()
endif()
