#pragma once
/// \file
/// Files written whole or not at all, and read with limits: what checkpoints, configs and logs
/// are written and read with. Errors are FileError, naming the file and the problem.

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#if __has_include(<unistd.h>) && __has_include(<fcntl.h>)
#include <fcntl.h>
#include <unistd.h>
#endif

namespace maskrl {

/// A file that cannot be read or written as asked (missing, of the wrong kind, too large, a
/// failed write); the message names the file and the problem.
class FileError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

/// What a path that is not a regular file is, for messages ("a directory", "a symbolic link",
/// "a device", ...; "" when it is a regular file or absent).
inline std::string special_file_kind(const std::filesystem::file_status& st) {
    namespace fs = std::filesystem;
    switch (st.type()) {
        case fs::file_type::not_found:
        case fs::file_type::regular: return "";
        case fs::file_type::directory: return "a directory";
        case fs::file_type::symlink: return "a symbolic link";
        case fs::file_type::block:
        case fs::file_type::character: return "a device";
        case fs::file_type::fifo: return "a FIFO";
        case fs::file_type::socket: return "a socket";
        default: return "not a regular file";
    }
}

#if __has_include(<unistd.h>) && __has_include(<fcntl.h>)
/// The first half of write_file_atomically: `bytes` in a new temporary file beside `path` (a
/// unique name, created exclusively and without following links), written, synced and closed.
/// Returns its name; on any failure it is removed and the error names `path`. A caller that
/// writes several files all or nothing stages each this way, then renames them all.
inline std::filesystem::path write_temporary_beside(const std::filesystem::path& path,
                                                    std::string_view bytes) {
    namespace fs = std::filesystem;
    const fs::path folder = path.has_parent_path() ? path.parent_path() : fs::path(".");
    static std::atomic<unsigned> counter{0};
    fs::path tmp;
    int fd = -1;
    for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
        tmp = folder / ("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()) +
                        "-" + std::to_string(counter++));
        fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
        if (fd < 0 && errno != EEXIST) break;
    }
    if (fd < 0)
        throw FileError(path.string() + ": cannot create a temporary file in " +
                              folder.string() + " (" + std::strerror(errno) + ")");
    const auto fail = [&](const std::string& what) {
        const int error = errno;
        if (fd >= 0) ::close(fd);
        ::unlink(tmp.c_str());
        throw FileError(path.string() + ": " + what + " failed (" + std::strerror(error) +
                              "); the previous file is unchanged");
    };
    for (std::size_t done = 0; done < bytes.size();) {
        const ::ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) fail("writing");
        done += static_cast<std::size_t>(n);
    }
    if (::fsync(fd) != 0) fail("syncing");
    if (::close(fd) != 0) {
        fd = -1;
        fail("closing");
    }
    return tmp;
}

/// Syncs the folder of `path`, so that a rename into it is on disk; a folder that refuses
/// fsync is no error.
inline void sync_folder_of(const std::filesystem::path& path) {
    const std::filesystem::path folder =
        path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
    if (const int dir = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dir >= 0) {
        ::fsync(dir);
        ::close(dir);
    }
}

/// Files written all or nothing: each staged in a temporary file beside its name as it is
/// added (write_temporary_beside), and all renamed into place by commit(). Until then no name
/// is touched; a failure, or the object's end without a commit, removes every temporary file.
class StagedFiles {
public:
    StagedFiles() = default;
    StagedFiles(const StagedFiles&) = delete;
    StagedFiles& operator=(const StagedFiles&) = delete;
    ~StagedFiles() {
        for (const auto& [path, tmp] : staged_) ::unlink(tmp.c_str());
    }

    /// Stages `bytes` for `path` (absent or a regular file; anything else is refused by name).
    void add(const std::filesystem::path& path, std::string_view bytes) {
        std::error_code ec;
        const std::string kind = special_file_kind(std::filesystem::symlink_status(path, ec));
        if (!kind.empty())
            throw FileError(path.string() + ": is " + kind +
                            "; only a regular file or a new path is written");
        staged_.emplace_back(path, write_temporary_beside(path, bytes));
    }

    /// Renames every staged file into place. Renames do not fail in a folder where the
    /// temporary files could be created, short of the disk failing; if one does, the ones
    /// not yet renamed are removed and the error names the file.
    void commit() {
        for (std::size_t i = 0; i < staged_.size(); ++i) {
            const auto& [path, tmp] = staged_[i];
            if (::rename(tmp.c_str(), path.c_str()) != 0) {
                const int error = errno;
                const std::string name = path.string();
                staged_.erase(staged_.begin(), staged_.begin() + static_cast<long>(i));  // renamed
                throw FileError(name + ": renaming its temporary file failed (" +
                                std::strerror(error) + ")");
            }
        }
        for (const auto& [path, tmp] : staged_) sync_folder_of(path);
        staged_.clear();
    }

private:
    std::vector<std::pair<std::filesystem::path, std::filesystem::path>> staged_;  // (name, temporary)
};
#endif

/// Writes `bytes` to `path` atomically. `path` must be absent or a regular file (a directory,
/// symbolic link, device, FIFO or socket is refused by name, never replaced). The bytes go to
/// a temporary file of a unique name beside it, created exclusively and without following
/// links (a planted link cannot redirect the write), then flushed, synced, renamed over `path`,
/// and the folder synced; on any failure the temporary file is removed and `path` is as
/// before.
inline void write_file_atomically(const std::filesystem::path& path, std::string_view bytes) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const std::string kind = special_file_kind(fs::symlink_status(path, ec));
    if (!kind.empty())
        throw FileError(path.string() + ": is " + kind +
                              "; only a regular file or a new path is written");
#if __has_include(<unistd.h>) && __has_include(<fcntl.h>)
    const fs::path tmp = write_temporary_beside(path, bytes);
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        const int error = errno;
        ::unlink(tmp.c_str());
        throw FileError(path.string() + ": renaming the temporary file failed (" +
                              std::strerror(error) + "); the previous file is unchanged");
    }
    sync_folder_of(path);
#else
    const fs::path tmp = path.string() + ".tmp";
    std::FILE* f = std::fopen(tmp.string().c_str(), "wb");
    if (!f) throw FileError(path.string() + ": cannot open " + tmp.string() + " for writing");
    const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size() &&
                         std::fflush(f) == 0;
    const bool closed = std::fclose(f) == 0;
    if (!written || !closed) {
        fs::remove(tmp, ec);
        throw FileError(path.string() + ": writing " + tmp.string() + " failed");
    }
    fs::rename(tmp, path, ec);
    if (ec) {
        fs::remove(tmp, ec);
        throw FileError(path.string() + ": cannot rename temporary file");
    }
#endif
}

/// Reads a whole regular file of at most `max_bytes` (a directory, device, FIFO or socket is
/// refused by name before it is opened, so /dev/zero cannot fill memory and a FIFO cannot
/// block); `what` starts every message. With `allow_pipe`, a FIFO or pipe (a shell's
/// `<(...)`) is read as a stream, still to `max_bytes` at most.
inline std::string read_regular_file(const std::filesystem::path& path, std::uint64_t max_bytes,
                                     const std::string& what, bool allow_pipe = false) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);  // follows links: the file read counts
    if (ec || !fs::exists(st))
        throw FileError(what + ": cannot open (missing or unreadable)");
    if (allow_pipe && st.type() == fs::file_type::fifo) {
        std::ifstream in(path, std::ios::binary);
        if (!in) throw FileError(what + ": cannot open");
        std::string bytes;
        char buffer[65536];
        while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
            bytes.append(buffer, static_cast<std::size_t>(in.gcount()));
            if (bytes.size() > max_bytes)
                throw FileError(what + ": more than the " + std::to_string(max_bytes) +
                                      " bytes allowed");
        }
        return bytes;
    }
    if (const std::string kind = special_file_kind(st); !kind.empty())
        throw FileError(what + ": is " + kind + ", not a regular file");
    const std::uintmax_t size = fs::file_size(path, ec);
    if (ec) throw FileError(what + ": cannot read its size (" + ec.message() + ")");
    if (size > max_bytes)
        throw FileError(what + ": " + std::to_string(size) + " bytes, more than the " +
                              std::to_string(max_bytes) + " allowed");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw FileError(what + ": cannot open (missing or unreadable)");
    std::string bytes(static_cast<std::size_t>(size), '\0');
    in.read(bytes.data(), static_cast<std::streamsize>(size));
    if (in.gcount() != static_cast<std::streamsize>(size) || in.peek() != EOF)
        throw FileError(what + ": changed while it was read");
    return bytes;
}

}  // namespace maskrl
