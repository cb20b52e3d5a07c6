#pragma once
// Checks on an output folder that the example programs run before any work, so that a run is
// never lost to a path its end cannot write. Each returns what is wrong as a phrase (empty when
// nothing is), and the program throws its own error type with the flag and path in front.

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <system_error>

#include <fcntl.h>
#include <stdlib.h>
#include <sys/file.h>
#include <sys/stat.h>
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

/// An exclusive lock on an output folder for as long as the object lives: a second run that
/// asks for the same folder is refused, told which process holds it. The lock is the kernel's
/// (flock on `DIR/.maskrl-lock`), so it goes with its process, even one killed with -9; the file
/// itself stays, holding the last holder's description. `Error` is the program's error type
/// (constructed from a message).
template <class Error>
class FolderLock {
  public:
    FolderLock(const std::filesystem::path& dir, const std::string& holder,
               const std::string& flag = "--out") {
        const std::filesystem::path path = dir / ".maskrl-lock";
        fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK, 0644);
        if (fd_ < 0)
            throw Error(flag + " " + dir.string() + ": cannot create its lock file " +
                             path.string() + " (" + std::strerror(errno) + ")");
        struct stat st {};
        if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
            ::close(fd_);
            throw Error(flag + " " + dir.string() + ": " + path.string() +
                             " is not a regular file");
        }
        // a hard link planted there would get the holder's text written into the file it
        // shares; and a lock file of several names is no lock file this program made
        if (st.st_nlink > 1) {
            ::close(fd_);
            throw Error(flag + " " + dir.string() + ": " + path.string() + " has " +
                             std::to_string(st.st_nlink) + " hard links (" + "its contents belong to another name as well" +
                             "); remove it and run again");
        }
        if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
            const int error = errno;
            char text[256] = {};
            const ssize_t got = ::pread(fd_, text, sizeof text - 1, 0);
            ::close(fd_);
            std::string who = got > 0 ? std::string(text, static_cast<std::size_t>(got)) : "";
            while (!who.empty() && (who.back() == '\n' || who.back() == '\0')) who.pop_back();
            if (error == EWOULDBLOCK)
                throw Error(flag + " " + dir.string() + ": in use by another run (" +
                                 (who.empty() ? "holder unknown" : who) + ")");
            throw Error(flag + " " + dir.string() + ": cannot lock " + path.string() + " (" +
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

}  // namespace example_files
