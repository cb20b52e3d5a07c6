# libFuzzer targets (clang only): cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++
#   -DMASKRL_FUZZ=ON; then scripts/fuzz.sh SECONDS.
foreach(target checkpoint config meta agent)
    add_executable(fuzz-${target} fuzz_${target}.cpp)
    target_link_libraries(fuzz-${target} PRIVATE maskrl::maskrl nlohmann_json::nlohmann_json)
    target_include_directories(fuzz-${target} PRIVATE ${PROJECT_SOURCE_DIR}/examples/nav)
    target_compile_options(fuzz-${target} PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
    target_link_options(fuzz-${target} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
# Writes the crafted training-state checkpoints of the corpus, and the crafted agents:
# make-corpus build-fuzz/corpus-checkpoint build-fuzz/corpus-agent
add_executable(make-corpus make_corpus.cpp)
target_link_libraries(make-corpus PRIVATE maskrl::maskrl)
