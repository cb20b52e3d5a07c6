#pragma once
/// \file
/// When a fork-join team is worth waking, judged from the timings of its own jobs.
///
/// On a machine whose cores other processes keep busy, a team loses in two ways. The system
/// preempts a worker in the middle of a chunk for a whole time slice (milliseconds), and the
/// caller, out of chunks, waits for it: a job of a few hundred microseconds then takes ten times
/// as long as the caller would have needed alone. And the workers seldom get a core at all: the
/// caller, which takes over the chunks they leave, ends up running nearly all of them (93 to
/// 98 % in `maskrl-nav train` beside two busy loops on 2 cores), while the workers' polling
/// between jobs takes CPU time from the caller's own. The first cost shows in the caller's wait; the second
/// shows nowhere in a job's timings (the caller's pace drops everywhere), so the gate reads it
/// from the share of the chunks the workers ran.
///
/// Stalls are rare events of large cost, so one job says little: the gate judges a window of
/// jobs, and when over it the team saved less time than it cost, or its workers ran less than a
/// quarter of their fair share of the chunks, the next jobs run on the caller alone (the
/// workers then sleep). That stretch doubles after each losing window, so that the probes of a
/// machine that stays busy cost ever less, and starts again from one window as soon as the
/// team wins one, so that a machine that became free gets its threads back within a stretch.
///
/// The gate only picks which threads run the chunks; the chunks and their arithmetic are the
/// same either way, so its decisions never change a result.

#include <algorithm>

namespace maskrl::detail {

/// Decides, job by job, whether a team runs the next job or its caller runs it alone.
class TeamGate {
public:
    /// A gate for a team of `threads` threads, the caller included (at least 2).
    explicit TeamGate(int threads) : threads_(threads) {}

    /// Team jobs judged together: enough for a few preemption stalls to average out.
    static constexpr int window = 32;
    /// The longest stretch of jobs on the caller alone between two windows on the team: on a
    /// machine that stays busy, one job in 129 then goes to the team, and at some 100 us a
    /// job, a machine that became free gets its threads back within half a second.
    static constexpr int max_serial_jobs = 128 * window;

    /// Whether the next job runs on the team; counts the job when it does not.
    bool next_on_team() {
        if (serial_left_ == 0) return true;
        --serial_left_;
        return false;
    }

    /// Records a job the team ran, in seconds: the caller spent `overhead` waking the team and
    /// waiting for chunks other threads held once it had none left, and `own` computing
    /// `own_chunks` of the job's `chunks`.
    void record(double own, int own_chunks, double overhead, int chunks) {
        // the team saved the caller's time for the other threads' chunks, at the caller's own
        // pace, and cost the overhead (a caller that ran none of the chunks saved at least that)
        const double saved = own_chunks > 0 ? own / own_chunks * (chunks - own_chunks) : overhead;
        gain_ += saved - overhead;
        chunks_ += chunks;
        others_chunks_ += chunks - own_chunks;
        if (++judged_ < window) return;
        // workers with the caller's share of the cores would run (threads - 1) / threads of
        // the chunks; a quarter of that says they were mostly off a core
        const bool starved = 4.0 * threads_ * others_chunks_ < (threads_ - 1.0) * chunks_;
        if (gain_ < 0 || starved) {
            serial_left_ = serial_stretch_;
            serial_stretch_ = std::min(2 * serial_stretch_, max_serial_jobs);
        } else {
            serial_stretch_ = window;
        }
        gain_ = 0;
        chunks_ = others_chunks_ = 0;
        judged_ = 0;
    }

    /// Jobs still to run on the caller alone before the team is tried again.
    int serial_left() const { return serial_left_; }

private:
    int threads_;
    double gain_ = 0;              // seconds the team saved over the window so far (< 0: lost)
    long long chunks_ = 0;         // the window's chunks so far
    long long others_chunks_ = 0;  // those the workers ran
    int judged_ = 0;               // team jobs recorded in the window so far
    int serial_left_ = 0;
    int serial_stretch_ = window;  // the caller-alone stretch after the next losing window
};

}  // namespace maskrl::detail
