#pragma once
// Scratch folders and whole-file reads for the nav example's file tests.

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace nav_example::testing {

/// An empty folder of its own under the temporary directory, made afresh.
inline std::filesystem::path scratch(const std::string& name) {
    const std::filesystem::path dir =
        std::filesystem::temp_directory_path() / ("maskrl-files-" + name);
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
}

/// The bytes of `path` ("" when it cannot be read).
inline std::string read_all(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

}  // namespace nav_example::testing
