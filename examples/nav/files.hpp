#pragma once
// maskrl-nav's file helpers and its user-error type, in one place for every subcommand.

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fcntl.h>
#include <filesystem>
#include <algorithm>
#include <initializer_list>
#include <new>
#include <vector>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>
#include <utility>
#include <maskrl/checkpoint.hpp>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <cstdint>
#include <string>
#include <string_view>
#include <system_error>

#include "../common/out_folder.hpp"
#include "../common/stop_signals.hpp"

namespace nav_example {

namespace fs = std::filesystem;
using nlohmann::json;

/// A user error (a bad flag, path or file): printed as one line, exit status 1.
struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// `j` as the text of a JSON file (indented, one final newline). A string that is not valid
/// UTF-8 (a file name, say) is written with U+FFFD in place of the bad bytes instead of
/// failing after the work is done.
inline std::string json_file_text(const json& j) {
    return j.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

/// SIGINT and SIGTERM (../common/stop_signals.hpp): `train` stops after the iteration in
/// progress (it polls stop_signal()), every other subcommand at once unless it is writing its
/// outputs, in which case once they are in place.
namespace signals = ::example_signals;
using example_signals::stop_signal;
using example_signals::StoppedBySignal;
using example_signals::WritingOutputs;

/// Writes `text` to `path` through a temporary file, so a crash never leaves half a file.
inline void write_text_file(const fs::path& path, const std::string& text) {
    const WritingOutputs writing;
    maskrl::write_file_atomically(path, text);
}

/// maskrl::StagedFiles that also holds back a stop by SIGINT or SIGTERM while its temporary
/// files exist (WritingOutputs).
class StagedFiles {
  public:
    void add(const fs::path& path, std::string_view bytes) { files_.add(path, bytes); }
    void commit() { files_.commit(); }

  private:
    const WritingOutputs writing_;  // declared first: destroyed after the files' cleanup
    maskrl::StagedFiles files_;
};

/// Refuses an empty output path up front (`flag` names the option), instead of failing after
/// the work with an empty name.
inline void require_output_path(const std::string& path, const std::string& flag) {
    if (path.empty()) throw UsageError(flag + ": an empty path");
}

/// Creates `dir` if needed and checks that files can be written in it (`flag` names the
/// option in errors).
inline void require_writable_dir(const fs::path& dir, const std::string& flag = "--out") {
    if (const std::string problem = example_files::unwritable_dir_problem(dir); !problem.empty())
        throw UsageError(flag + " " + dir.string() + ": " + problem);
}

/// Why a file of several names is never written through: its contents are another name's too.
inline constexpr const char* shared_file_note = "its contents belong to another name as well";

/// The output folder's lock (examples/common/out_folder.hpp), refusing with UsageError.
using FolderLock = example_files::FolderLock<UsageError>;

/// A log written as it grows (train.csv): every write checked, so a full disk or a file-size
/// limit stops the run with the file's name instead of leaving a cut row behind.
class LogFile {
  public:
    /// Opens `path` (a regular file or a new path; never through a symlink), emptied, or kept
    /// and written on at its end with `append`.
    explicit LogFile(const fs::path& path, bool append = false) : path_(path) {
        // emptied only once it is known to be a file of this one name (O_TRUNC would empty
        // the file a planted hard link shares before anything could be checked)
        fd_ = ::open(path.c_str(),
                     O_WRONLY | O_CREAT | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK |
                         (append ? O_APPEND : 0),
                     0644);
        if (fd_ < 0) fail("cannot open for writing");
        struct stat st {};
        std::string refused;
        if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode))
            refused = "is not a regular file";
        else if (st.st_nlink > 1)
            refused = "has " + std::to_string(st.st_nlink) + " hard links (" + shared_file_note +
                      "); not written";
        if (refused.empty() && !append && ::ftruncate(fd_, 0) != 0) refused = "cannot empty it";
        if (!refused.empty()) {
            ::close(fd_);
            fd_ = -1;
            throw maskrl::FileError(path_.string() + ": " + refused);
        }
        size_ = append ? static_cast<std::uint64_t>(st.st_size) : 0;
    }
    ~LogFile() {
        if (fd_ >= 0) ::close(fd_);
    }
    LogFile(const LogFile&) = delete;
    LogFile& operator=(const LogFile&) = delete;

    /// Appends `text` whole, or throws naming the file (a short write is undone).
    void write(std::string_view text) {
        std::size_t done = 0;
        while (done < text.size()) {
            const ssize_t n = ::write(fd_, text.data() + done, text.size() - done);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) {
                const int error = n < 0 ? errno : ENOSPC;
                // leave whole rows only, so the log stays readable for --resume
                if (::ftruncate(fd_, static_cast<off_t>(size_)) == 0)
                    (void)::lseek(fd_, static_cast<off_t>(size_), SEEK_SET);
                errno = error;
                fail("write failed");
            }
            done += static_cast<std::size_t>(n);
        }
        size_ += text.size();
    }
    /// Flushes to the disk and closes; throws naming the file.
    void close() {
        if (fd_ < 0) return;
        const int fd = std::exchange(fd_, -1);
        if (::fsync(fd) != 0 && errno != EINVAL) {
            const int error = errno;
            ::close(fd);
            errno = error;
            fail("fsync failed");
        }
        if (::close(fd) != 0) fail("close failed");
    }

  private:
    [[noreturn]] void fail(const std::string& what) const {
        throw maskrl::FileError(path_.string() + ": " + what + " (" + std::strerror(errno) + ")");
    }
    fs::path path_;
    int fd_ = -1;
    std::uint64_t size_ = 0;
};

/// The time now in UTC, as "2026-12-16 04:30:00 UTC" (for lock holders and logs).
inline std::string utc_now() {
    const std::time_t now = std::time(nullptr);
    std::tm parts{};
    char text[32] = "unknown time";
    if (::gmtime_r(&now, &parts) != nullptr)
        std::strftime(text, sizeof text, "%Y-%m-%d %H:%M:%S UTC", &parts);
    return text;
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

/// Refuses, before any work, the outputs `names` in `dir` (given as `flag`) that the writes at
/// the end would refuse: a path there that is a directory, symbolic link, device, FIFO or
/// socket (only a regular file or a new path is written).
template <class Names = std::initializer_list<const char*>>
void require_replaceable_outputs(const fs::path& dir, const Names& names,
                                 const std::string& flag) {
    for (const auto& name : names)
        if (const std::string problem = example_files::unreplaceable_output_problem(dir / name);
            !problem.empty())
            throw UsageError(flag + " " + dir.string() + ": " + problem);
}

/// require_replaceable_outputs for the one output file `path` (given as `flag`).
inline void require_replaceable_output(const fs::path& path, const std::string& flag) {
    if (const std::string problem = example_files::unreplaceable_output_problem(path);
        !problem.empty())
        throw UsageError(flag + " " + problem);
}

/// Largest JSON text maskrl-nav reads (config files, checkpoint metadata), and deepest nesting
/// of arrays and objects accepted in it: both checked before parsing, so a hostile file can
/// neither make anything recurse that deep nor take gigabytes (a parsed document holds about
/// 17 times its text). Configs and metadata are a few kilobytes.
inline constexpr std::uint64_t max_json_bytes = std::uint64_t{1} << 20;
inline constexpr int max_json_depth = 64;

namespace detail {

/// Refuses a JSON text that is too large or nested too deep, or holds a NUL byte (the parser
/// would take the NUL for the end and ignore whatever follows it).
inline void check_json_text(std::string_view text, const std::string& what) {
    if (text.size() > max_json_bytes)
        throw UsageError(what + ": " + std::to_string(text.size()) + " bytes of JSON, more than " +
                         "the " + std::to_string(max_json_bytes) + " (1 MiB) accepted");
    if (const std::size_t nul = text.find('\0'); nul != std::string_view::npos)
        throw UsageError(what + ": a NUL byte at offset " + std::to_string(nul) +
                         " (JSON text holds none; nothing may follow the document)");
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
}

/// A key or value text for an error message, cut to 80 characters.
inline std::string cut_for_message(std::string text) {
    return text.size() > 80 ? text.substr(0, 77) + "..." : text;
}

}  // namespace detail

/// Parses `text` as JSON; `what` names its source in errors (cut to a readable length). Refused
/// by name: more than max_json_bytes, deeper than max_json_depth, a NUL byte or any other text
/// after the document, a key given twice in one object (the parser would keep the last one
/// silently), a number beyond double, and running out of memory.
inline json parse_json_limited(std::string_view text, const std::string& what) {
    detail::check_json_text(text, what);
    // keys seen in each open object (an array's entry stays empty), and the path to the key
    std::vector<std::vector<std::string>> keys;
    std::vector<std::string> path;
    const json::parser_callback_t no_duplicates = [&](int, json::parse_event_t event,
                                                      json& parsed) {
        switch (event) {
            case json::parse_event_t::object_start:
            case json::parse_event_t::array_start:
                keys.emplace_back();
                path.emplace_back(event == json::parse_event_t::array_start ? "[]" : "");
                break;
            case json::parse_event_t::object_end:
            case json::parse_event_t::array_end:
                keys.pop_back();
                path.pop_back();
                break;
            case json::parse_event_t::key: {
                const std::string& key = parsed.get_ref<const std::string&>();
                std::vector<std::string>& seen = keys.back();
                path.back() = key;
                if (std::find(seen.begin(), seen.end(), key) != seen.end()) {
                    std::string where;
                    for (const std::string& part : path) where += (where.empty() ? "" : ".") + part;
                    throw UsageError(what + ": key '" + detail::cut_for_message(where) +
                                     "' given twice (a JSON object holds each key once)");
                }
                seen.push_back(key);
                break;
            }
            case json::parse_event_t::value: break;
        }
        return true;
    };
    try {
        return json::parse(text, no_duplicates);
    } catch (const json::out_of_range& e) {  // a number beyond double: 1e999, 400 digits
        std::string message = e.what();
        if (message.size() > 200) message = message.substr(0, 200) + "...";
        throw UsageError(what + ": a number too large for a double (" + message + ")");
    } catch (const json::exception& e) {
        std::string message = e.what();
        if (message.size() > 200) message = message.substr(0, 200) + "...";
        throw UsageError(what + ": not valid JSON (" + message + ")");
    } catch (const std::bad_alloc&) {
        throw UsageError(what + ": not enough memory to parse its " +
                         std::to_string(text.size()) + " bytes of JSON");
    }
}

/// Runs `read`, a reader of the file `origin`, so that running out of memory reads as an error
/// that names the file instead of a bare std::bad_alloc.
template <class Read>
auto naming_allocation_failure(const std::string& origin, Read&& read) -> decltype(read()) {
    try {
        return read();
    } catch (const std::bad_alloc&) {
        throw maskrl::FileError(origin + ": not enough memory to read it");
    }
}

/// maskrl::read_checkpoint_file, with an allocation failure named by the file.
inline maskrl::CheckpointSections read_checkpoint_named(const fs::path& path) {
    return naming_allocation_failure(path.string(),
                                     [&] { return maskrl::read_checkpoint_file(path); });
}

/// Parses the JSON file `path` (given as `--config`): a regular file or a pipe (`<(...)`), of
/// at most max_json_bytes.
inline json read_json_file(const fs::path& path) {
    if (path.empty()) throw UsageError("--config: an empty path (leave the flag out for none)");
    const std::string what = "--config " + path.string();
    std::string text;
    try {
        text = maskrl::read_regular_file(path, max_json_bytes, what, /*allow_pipe=*/true);
    } catch (const maskrl::FileError& e) {
        throw UsageError(e.what());
    }
    return parse_json_limited(text, what);
}

/// Refuses to replace the report `name` (eval.json, search.json) in `dir` (given as `flag`)
/// that another configuration wrote, unless `force`: the results of another agent, seed or
/// setting would be lost. A report of the same `config` is replaced (the same configuration
/// gives the same results), and so is none; one that cannot be read is refused as well.
inline void require_same_report(const fs::path& dir, const char* name, const json& config,
                                bool force, const std::string& flag) {
    const fs::path path = dir / name;
    std::error_code ec;
    if (force || !fs::is_regular_file(fs::symlink_status(path, ec))) return;
    const std::string where = flag + " " + dir.string() + ": holds the " + name + " of ";
    json earlier;
    try {
        earlier = parse_json_limited(maskrl::read_regular_file(path, max_json_bytes, path.string()),
                                     path.string());
    } catch (const std::exception& e) {
        throw UsageError(where + "an earlier run that cannot be read (" + e.what() +
                         "); pass --force to replace it");
    }
    const auto it = earlier.is_object() ? earlier.find("config") : earlier.end();
    if (it != earlier.end() && *it == config) return;
    const auto named = [&](const char* key) {
        return it != earlier.end() && it->is_object() && it->contains(key) ? (*it)[key].dump()
                                                                          : std::string("?");
    };
    throw UsageError(where + "another configuration (agent " + named("agent") + ", seed " +
                     named("seed") + "); pass --force to replace it, or choose another --out");
}

}  // namespace nav_example
