# maskrl_probe(<result> NAME <label> PACKAGE <debian packages> FIND "<find_package args>"
#              LINK <targets> SOURCE <C++ program> PART <what it turns on>
#              [PRELUDE <CMake code before find_package>] [HINTS <regex> <package> ...])
#
# Tries an optional dependency in a child CMake run, so that a package whose own config file is
# broken (oneDNN's dnnl-config.cmake requires OpenCL, which Debian's libdnnl-dev only
# recommends) can never stop the configure of maskrl or of a project that uses it. The child
# configures a one-file project that calls find_package(<FIND> REQUIRED), then builds and links
# <SOURCE> against <LINK>: a package counts as usable only when a program links against it.
#
# Sets <result> to TRUE or FALSE in the caller's scope and, when FALSE, prints one line naming
# the part, why it is off and the Debian package to install. HINTS pairs a regular expression
# for the child's output with the package that fixes it (for example "OpenCL"
# "ocl-icd-opencl-dev"). The child's full output stays in <binary dir>/maskrl-probes/<label>.log.
set(MASKRL_PROBE_CMAKE_DIR "${CMAKE_CURRENT_LIST_DIR}")

function(maskrl_probe result)
    cmake_parse_arguments(PARSE_ARGV 1 P "" "NAME;PACKAGE;SOURCE;PART;PRELUDE" "FIND;LINK;HINTS")
    list(GET P_FIND 0 package_name)
    set(dir "${CMAKE_BINARY_DIR}/maskrl-probes/${P_NAME}")
    file(REMOVE_RECURSE "${dir}")
    file(MAKE_DIRECTORY "${dir}/src")
    list(JOIN P_FIND " " find_args)
    list(JOIN P_LINK " " link_targets)
    file(WRITE "${dir}/src/CMakeLists.txt"
        "cmake_minimum_required(VERSION 3.21)\n"
        "project(maskrl_probe_${P_NAME} LANGUAGES C CXX)\n"
        "${P_PRELUDE}\n"
        "find_package(${find_args} QUIET)\n"
        "if(NOT ${package_name}_FOUND)\n"
        "    message(FATAL_ERROR \"MASKRL_PROBE_NOT_FOUND\")\n"
        "endif()\n"
        "add_executable(probe probe.cpp)\n"
        "target_link_libraries(probe PRIVATE ${link_targets})\n")
    file(WRITE "${dir}/src/probe.cpp" "${P_SOURCE}\n")
    # What the child must see as the caller sees it: compilers, search paths, package dirs.
    set(args -S "${dir}/src" -B "${dir}/build" "-DCMAKE_BUILD_TYPE=Release")
    if(CMAKE_GENERATOR)
        list(APPEND args -G "${CMAKE_GENERATOR}")
    endif()
    foreach(var CMAKE_C_COMPILER CMAKE_CXX_COMPILER CMAKE_PREFIX_PATH CMAKE_MODULE_PATH
            CMAKE_FIND_ROOT_PATH CMAKE_SYSROOT CMAKE_TOOLCHAIN_FILE CMAKE_MAKE_PROGRAM
            ${package_name}_DIR ${package_name}_ROOT)
        if(DEFINED ${var} AND NOT "${${var}}" STREQUAL "")
            string(REPLACE ";" "\\;" value "${${var}}")
            list(APPEND args "-D${var}=${value}")
        endif()
    endforeach()
    execute_process(COMMAND "${CMAKE_COMMAND}" ${args}
        RESULT_VARIABLE configure_rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
    set(build_rc 1)
    if(configure_rc EQUAL 0)
        execute_process(COMMAND "${CMAKE_COMMAND}" --build "${dir}/build"
            RESULT_VARIABLE build_rc OUTPUT_VARIABLE build_out ERROR_VARIABLE build_out)
        string(APPEND out "${build_out}")
    endif()
    file(WRITE "${dir}.log" "${out}")
    if(build_rc EQUAL 0)
        set(${result} TRUE PARENT_SCOPE)
        return()
    endif()
    set(${result} FALSE PARENT_SCOPE)
    if(out MATCHES "MASKRL_PROBE_NOT_FOUND")
        message(STATUS "maskrl: ${P_NAME} not found (apt-get install ${P_PACKAGE}): ${P_PART} off")
        return()
    endif()
    # Installed but unusable: name the package that fixes the first hint that matches.
    set(fix "${P_PACKAGE}")
    set(why "its CMake package or its libraries do not work")
    while(P_HINTS)
        list(POP_FRONT P_HINTS pattern package)
        if(out MATCHES "${pattern}")
            set(fix "${package}")
            set(why "it needs ${pattern}")
            break()
        endif()
    endwhile()
    message(STATUS "maskrl: ${P_NAME} is installed but unusable (${why}; apt-get install ${fix};"
        " see ${dir}.log): ${P_PART} off")
endfunction()
