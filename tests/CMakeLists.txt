maskrl_require(doctest doctest-dev)

# One file per topic (unit-<topic>.cpp) sharing one doctest main.
file(GLOB MASKRL_UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit-*.cpp)
add_executable(maskrl-tests main.cpp ${MASKRL_UNIT_SOURCES})
target_link_libraries(maskrl-tests PRIVATE maskrl::maskrl doctest::doctest)
# designated initialisers that leave fields at their defaults are the intended way to
# configure (PpoConfig); g++ warns about them under -Wextra
target_compile_options(maskrl-tests PRIVATE -Wall -Wextra -Wpedantic
    -Wno-missing-field-initializers $<$<CONFIG:Release>:-O2>)
target_compile_definitions(maskrl-tests PRIVATE
    MASKRL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
if(MASKRL_SANITIZE)
    target_compile_options(maskrl-tests PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
        -fno-sanitize-recover=all)
    target_link_options(maskrl-tests PRIVATE -fsanitize=address,undefined)
endif()

include(${doctest_DIR}/doctest.cmake OPTIONAL RESULT_VARIABLE MASKRL_DOCTEST_CMAKE)
add_test(NAME maskrl-tests COMMAND maskrl-tests)

# The packaging itself: an outside project consumes maskrl three ways.
add_test(NAME maskrl-packaging
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/packaging/run.sh ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/packaging)

# The maskrl-nav example: its parts (settings, train, evaluate) and its command line.
if(MASKRL_BUILD_EXAMPLES)
    add_executable(maskrl-nav-tests nav-example/unit-nav-example.cpp
        nav-example/unit-nav-search-example.cpp)
    target_link_libraries(maskrl-nav-tests PRIVATE maskrl::maskrl doctest::doctest
        nlohmann_json::nlohmann_json)
    target_compile_definitions(maskrl-nav-tests PRIVATE
        MASKRL_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
    target_compile_options(maskrl-nav-tests PRIVATE -Wall -Wextra $<$<CONFIG:Release>:-O2>)
    add_test(NAME maskrl-nav-tests COMMAND maskrl-nav-tests)
    add_test(NAME maskrl-nav-cli
        COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nav-cli.sh $<TARGET_FILE:maskrl-nav>
                ${CMAKE_CURRENT_BINARY_DIR}/nav-cli)
endif()

# The soak program (not a ctest test; scripts/soak.sh runs it, under the sanitizers).
add_executable(maskrl-soak soak/soak.cpp)
target_link_libraries(maskrl-soak PRIVATE maskrl::maskrl)
target_compile_options(maskrl-soak PRIVATE -Wall -Wextra -Wno-missing-field-initializers
    $<$<CONFIG:Release>:-O2>)
if(MASKRL_SANITIZE)
    target_compile_options(maskrl-soak PRIVATE -fsanitize=address,undefined
        -fno-omit-frame-pointer -fno-sanitize-recover=all)
    target_link_options(maskrl-soak PRIVATE -fsanitize=address,undefined)
endif()
