# A project outside the maskrl tree that uses it in one of three ways, chosen by MASKRL_VIA:
#   subdirectory  add_subdirectory(<maskrl source>)
#   fetchcontent  FetchContent from the local source path
#   package       find_package(maskrl CONFIG) after `cmake --install`
cmake_minimum_required(VERSION 3.21)
project(maskrl_consumer LANGUAGES CXX)

if(MASKRL_VIA STREQUAL "subdirectory")
    add_subdirectory(${MASKRL_SOURCE_DIR} maskrl)
elseif(MASKRL_VIA STREQUAL "fetchcontent")
    include(FetchContent)
    FetchContent_Declare(maskrl SOURCE_DIR ${MASKRL_SOURCE_DIR})
    FetchContent_MakeAvailable(maskrl)
elseif(MASKRL_VIA STREQUAL "package")
    find_package(maskrl 0.1 CONFIG REQUIRED)
else()
    message(FATAL_ERROR "set MASKRL_VIA to subdirectory, fetchcontent or package")
endif()

# maskrl as a subproject must leave the parent's build type alone (the consumer sets none).
if(NOT MASKRL_VIA STREQUAL "package" AND CMAKE_BUILD_TYPE)
    message(FATAL_ERROR "maskrl set the parent project's CMAKE_BUILD_TYPE to '${CMAKE_BUILD_TYPE}'")
endif()

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE maskrl::maskrl)

# The installed package also gets a user's whole path: train, save, load in a second process,
# act (squad.cpp, MultiDiscrete with a conditional mask; run.sh runs both modes). Optimised
# here, as a user's release build would be; the one-way build keeps the other two quick.
if(MASKRL_VIA STREQUAL "package")
    add_executable(squad squad.cpp)
    # the networks and PPO's learner compiled once, in the program (maskrl::instances)
    target_link_libraries(squad PRIVATE maskrl::maskrl maskrl::instances)
    target_compile_options(squad PRIVATE -O2)
endif()
