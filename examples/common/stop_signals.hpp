#pragma once
// SIGINT and SIGTERM for the example programs: a program stops at its next safe point, says in
// one line what it kept, and never leaves a temporary file behind. A training loop polls
// stop_signal() and stops after the iteration in progress; any other subcommand stops at once,
// unless it is writing its outputs (a WritingOutputs is alive), and then once they are whole
// and in place. The process ends with status 128 + signal.

#include <atomic>
#include <csignal>
#include <stdexcept>
#include <string>

#include <unistd.h>

namespace example_signals {

/// The signal that asked the program to stop (0: none yet).
inline std::atomic<int> received{0};
/// Output writes in progress (WritingOutputs); a stop waits until there are none.
inline std::atomic<int> writes{0};
/// Whether the program polls `received` itself (a training loop) instead of stopping at once.
inline std::atomic<bool> polled{false};
/// The program's name, for the line a stop prints (set by install, before any handler runs).
inline const char* program = "maskrl";

/// Ends the process after a stop with one line (async-signal-safe: write and _exit only).
[[noreturn]] inline void exit_stopped(int sig, bool after_writes = false) {
    const auto say = [](const char* text) {
        std::size_t n = 0;
        while (text[n] != '\0') ++n;
        (void)!::write(STDERR_FILENO, text, n);
    };
    say(program);
    say(": stopped by ");
    say(sig == SIGINT ? "SIGINT" : "SIGTERM");
    say(after_writes ? " while it wrote its outputs: stopped once those in progress were whole "
                       "and in place (none is left half written)\n"
                     : " before its outputs were written: none was written or changed\n");
    ::_exit(128 + sig);
}

inline void on_signal(int sig) {
    received.store(sig);
    if (!polled.load() && writes.load() == 0) exit_stopped(sig);
}

/// Installs the handler for SIGINT and SIGTERM for the program `name` (a string that outlives
/// the process, such as a literal); with `poll`, they only set received().
inline void install(const char* name, bool poll) {
    program = name;
    polled.store(poll);
    struct sigaction action {};
    action.sa_handler = on_signal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    ::sigaction(SIGINT, &action, nullptr);
    ::sigaction(SIGTERM, &action, nullptr);
}

/// "SIGINT", "SIGTERM" or "signal N".
inline std::string name(int sig) {
    return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "signal " + std::to_string(sig);
}

/// The signal that asked the program to stop, or 0.
inline int stop_signal() { return received.load(); }

/// A run stopped by SIGINT or SIGTERM at a safe point: what() says what was kept and how to go
/// on; the program's main prints it and returns 128 + signal.
struct StoppedBySignal : std::runtime_error {
    StoppedBySignal(int sig, const std::string& what) : std::runtime_error(what), signal(sig) {}
    int signal;
};

/// Holds back a stop by SIGINT or SIGTERM while outputs are written (their temporary files
/// exist), and carries it out when the last write is done, unless the program polls for it.
class WritingOutputs {
  public:
    WritingOutputs() { ++writes; }
    ~WritingOutputs() {
        if (--writes == 0 && !polled.load())
            if (const int sig = received.load(); sig != 0) exit_stopped(sig, /*after_writes=*/true);
    }
    WritingOutputs(const WritingOutputs&) = delete;
    WritingOutputs& operator=(const WritingOutputs&) = delete;
};

}  // namespace example_signals
