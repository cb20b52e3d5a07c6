#pragma once
// maskrl-nav's file helpers and its user-error type, in one place for every subcommand.

#include <filesystem>
#include <fstream>
#include <maskrl/checkpoint.hpp>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <cstdint>
#include <string>
#include <string_view>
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

/// Refuses to write `out` (given as `flag`) when it already exists, unless `force`, and
/// always when it is the same file as `input` (an output never replaces its own input).
inline void require_new_output(const fs::path& out, bool force, const std::string& flag,
                               const fs::path& input = {}) {
    std::error_code ec;
    if (!input.empty() && fs::exists(out, ec) && fs::equivalent(out, input, ec))
        throw UsageError(flag + " " + out.string() + ": is the input file itself");
    if (fs::exists(fs::symlink_status(out, ec)) && !force)
        throw UsageError(flag + " " + out.string() + ": already exists; pass --force to replace it");
}

/// Largest config file read, and deepest nesting of arrays and objects accepted in any JSON
/// maskrl-nav reads (config files, checkpoint metadata): checked before parsing, so a hostile
/// file cannot make anything recurse that deep.
inline constexpr std::uint64_t max_config_bytes = std::uint64_t{16} << 20;
inline constexpr int max_json_depth = 64;

/// Parses `text` as JSON; `what` names its source in errors (cut to a readable length).
inline json parse_json_limited(std::string_view text, const std::string& what) {
    int depth = 0;
    bool in_string = false, escaped = false;
    for (const char c : text) {
        if (in_string) {  // brackets inside strings do not nest
            if (escaped)
                escaped = false;
            else if (c == '\\')
                escaped = true;
            else if (c == '"')
                in_string = false;
            continue;
        }
        if (c == '"') in_string = true;
        else if (c == '[' || c == '{') {
            if (++depth > max_json_depth)
                throw UsageError(what + ": nested more than " + std::to_string(max_json_depth) +
                                 " levels deep");
        } else if (c == ']' || c == '}') {
            --depth;
        }
    }
    try {
        return json::parse(text);
    } catch (const json::parse_error& e) {
        std::string message = e.what();
        if (message.size() > 200) message = message.substr(0, 200) + "...";
        throw UsageError(what + ": not valid JSON (" + message + ")");
    }
}

/// Parses the JSON file `path` (given as `--config`): a regular file or a pipe (`<(...)`), of
/// at most max_config_bytes.
inline json read_json_file(const fs::path& path) {
    const std::string what = "--config " + path.string();
    std::string text;
    try {
        text = maskrl::read_regular_file(path, max_config_bytes, what, /*allow_pipe=*/true);
    } catch (const maskrl::CheckpointError& e) {
        throw UsageError(e.what());
    }
    return parse_json_limited(text, what);
}

}  // namespace nav_example
