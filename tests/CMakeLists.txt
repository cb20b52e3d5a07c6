maskrl_require(doctest doctest-dev)

# One file per topic (unit-<topic>.cpp) sharing one doctest main.
file(GLOB MASKRL_UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit-*.cpp)
add_executable(maskrl-tests main.cpp ${MASKRL_UNIT_SOURCES})
target_link_libraries(maskrl-tests PRIVATE maskrl::maskrl doctest::doctest)
target_compile_options(maskrl-tests PRIVATE -Wall -Wextra -Wpedantic $<$<CONFIG:Release>:-O2>)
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
