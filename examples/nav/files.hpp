#pragma once
// maskrl-nav's file helpers and its user-error type, in one place for every subcommand.

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fcntl.h>
#include <filesystem>
#include <initializer_list>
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
    // a probe file of a new, unique name (never a planted file or a symlink's target)
    std::string probe = (dir / ".maskrl-write-test-XXXXXX").string();
    const int fd = ::mkstemp(probe.data());
    if (fd < 0)
        throw UsageError(flag + " " + dir.string() + ": directory is not writable (" +
                         std::strerror(errno) + ")");
    ::close(fd);
    ::unlink(probe.c_str());
}

/// An exclusive lock on an output folder for as long as the object lives: a second run that
/// asks for the same folder is refused, told which process holds it. The lock is the kernel's
/// (flock on `DIR/.maskrl-lock`), so it goes with its process, even one killed with -9; the file
/// itself stays, holding the last holder's description.
class FolderLock {
  public:
    FolderLock(const fs::path& dir, const std::string& holder, const std::string& flag = "--out") {
        const fs::path path = dir / ".maskrl-lock";
        fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK, 0644);
        if (fd_ < 0)
            throw UsageError(flag + " " + dir.string() + ": cannot create its lock file " +
                             path.string() + " (" + std::strerror(errno) + ")");
        struct stat st {};
        if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
            ::close(fd_);
            throw UsageError(flag + " " + dir.string() + ": " + path.string() +
                             " is not a regular file");
        }
        if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
            const int error = errno;
            char text[256] = {};
            const ssize_t got = ::pread(fd_, text, sizeof text - 1, 0);
            ::close(fd_);
            std::string who = got > 0 ? std::string(text, static_cast<std::size_t>(got)) : "";
            while (!who.empty() && (who.back() == '\n' || who.back() == '\0')) who.pop_back();
            if (error == EWOULDBLOCK)
                throw UsageError(flag + " " + dir.string() + ": in use by another run (" +
                                 (who.empty() ? "holder unknown" : who) + ")");
            throw UsageError(flag + " " + dir.string() + ": cannot lock " + path.string() + " (" +
                             std::strerror(error) + ")");
        }
        const std::string text = holder + ", process " + std::to_string(::getpid()) + "\n";
        if (::ftruncate(fd_, 0) != 0 ||
            ::pwrite(fd_, text.data(), text.size(), 0) != static_cast<ssize_t>(text.size())) {
            // the lock holds without its description; say nothing more than the lock itself
        }
    }
    ~FolderLock() {
        if (fd_ >= 0) ::close(fd_);  // closing releases the lock
    }
    FolderLock(const FolderLock&) = delete;
    FolderLock& operator=(const FolderLock&) = delete;

  private:
    int fd_ = -1;
};

/// A log written as it grows (train.csv): every write checked, so a full disk or a file-size
/// limit stops the run with the file's name instead of leaving a cut row behind.
class LogFile {
  public:
    /// Opens `path` (a regular file or a new path; never through a symlink), emptied, or kept
    /// and written on at its end with `append`.
    explicit LogFile(const fs::path& path, bool append = false) : path_(path) {
        fd_ = ::open(path.c_str(),
                     O_WRONLY | O_CREAT | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK |
                         (append ? O_APPEND : O_TRUNC),
                     0644);
        if (fd_ < 0) fail("cannot open for writing");
        struct stat st {};
        if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
            ::close(fd_);
            fd_ = -1;
            throw maskrl::CheckpointError(path_.string() + ": is not a regular file");
        }
        size_ = static_cast<std::uint64_t>(st.st_size);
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
        throw maskrl::CheckpointError(path_.string() + ": " + what + " (" + std::strerror(errno) +
                                      ")");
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
inline void require_replaceable_outputs(const fs::path& dir,
                                        std::initializer_list<const char*> names,
                                        const std::string& flag) {
    for (const char* name : names) {
        const fs::path path = dir / name;
        std::error_code ec;
        const std::string kind = maskrl::detail::special_file_kind(fs::symlink_status(path, ec));
        if (!kind.empty())
            throw UsageError(flag + " " + dir.string() + ": " + path.string() + " is " + kind +
                             "; only a regular file or a new path is written there");
    }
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
    } catch (const json::out_of_range& e) {  // a number beyond double: 1e999, 400 digits
        std::string message = e.what();
        if (message.size() > 200) message = message.substr(0, 200) + "...";
        throw UsageError(what + ": a number too large for a double (" + message + ")");
    } catch (const json::exception& e) {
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
