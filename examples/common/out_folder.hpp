#pragma once
// Checks on an output folder that the example programs run before any work, so that a run is
// never lost to a path its end cannot write. Each returns what is wrong as a phrase (empty when
// nothing is), and the program throws its own error type with the flag and path in front.

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <system_error>

#include <stdlib.h>
#include <unistd.h>

#include <maskrl/file_io.hpp>

namespace example_files {

/// Creates `dir` if needed and checks that a file can be created in it, with a probe file of a
/// new, unique name (never a planted file or a symbolic link's target), removed at once.
inline std::string unwritable_dir_problem(const std::filesystem::path& dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
        return "cannot create the directory" + (ec ? " (" + ec.message() + ")" : std::string());
    std::string probe = (dir / ".maskrl-write-test-XXXXXX").string();
    const int fd = ::mkstemp(probe.data());
    if (fd < 0) return std::string("directory is not writable (") + std::strerror(errno) + ")";
    ::close(fd);
    ::unlink(probe.c_str());
    return {};
}

/// Why the output `path` cannot be replaced by a regular-file write: it is a directory,
/// symbolic link, device, FIFO or socket. Empty for a regular file or a new path.
inline std::string unreplaceable_output_problem(const std::filesystem::path& path) {
    std::error_code ec;
    const std::string kind = maskrl::special_file_kind(std::filesystem::symlink_status(path, ec));
    if (kind.empty()) return {};
    return path.string() + " is " + kind + "; only a regular file or a new path is written there";
}

}  // namespace example_files
