#pragma once
// maskrl-nav's file helpers and its user-error type, in one place for every subcommand.

#include <filesystem>
#include <fstream>
#include <maskrl/checkpoint.hpp>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <system_error>

namespace nav_example {

namespace fs = std::filesystem;
using nlohmann::json;

/// A user error (a bad flag, path or file): printed as one line, exit status 1.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// Writes `text` to `path` through a temporary file, so a crash never leaves half a file.
inline void write_text_file(const fs::path& path, const std::string& text) {
    maskrl::write_file_atomically(path, text);
}

/// Creates `dir` if needed and checks that files can be written in it (`flag` names the
/// option in errors).
inline void require_writable_dir(const fs::path& dir, const std::string& flag = "--out") {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir))
        throw UsageError(flag + " " + dir.string() + ": cannot create the directory" +
                         (ec ? " (" + ec.message() + ")" : ""));
    const fs::path probe = dir / ".maskrl-write-test";
    { std::ofstream(probe) << "x"; }
    if (!fs::exists(probe))
        throw UsageError(flag + " " + dir.string() + ": directory is not writable");
    fs::remove(probe, ec);
}

/// Creates the folder a file is written into (`--out FILE`), if the path has one.
inline void require_writable_parent(const fs::path& file) {
    if (file.has_parent_path()) require_writable_dir(file.parent_path());
}

/// Parses the JSON file `path` (given as `--config`).
inline json read_json_file(const fs::path& path) {
    std::ifstream in(path);
    if (!in) throw UsageError("--config " + path.string() + ": cannot open");
    try {
        return json::parse(in);
    } catch (const json::parse_error& e) {
        throw UsageError("--config " + path.string() + ": not valid JSON (" + e.what() + ")");
    }
}

}  // namespace nav_example
