#pragma once
/// \file
/// When a fork-join team is worth waking, judged by timing its caller's jobs on the team and
/// alone.
///
/// On a machine whose cores other processes keep busy, a team can lose: the system preempts
/// a worker in the middle of a chunk for a whole time slice (milliseconds) and the caller,
/// out of chunks, waits for it; or the workers seldom get a core, and the caller, which takes
/// over the chunks they leave, also runs slower than alone, because its own threads now
/// compete with it for the cores. Estimates made inside a team job missed the second cost
/// (in an earlier version, `maskrl-nav eval` beside two busy loops on 2 cores ran 10 to 15 %
/// slower on 2 threads than on 1 while the gate saw the team win), so the gate compares
/// like with like: wall seconds per chunk, the time between jobs included, on the team and
/// on the caller alone.
///
/// The gate starts with a window of jobs on the caller alone, which measures its pace. A team
/// window of up to 32 jobs is lost when its jobs took longer per chunk than that pace, or its
/// workers ran less than a quarter of their fair share of the chunks; it ends at once, lost,
/// when it falls more than a millisecond (about one stall) behind. After a lost window the
/// next jobs run on the caller alone (the workers then sleep), and that stretch, which also
/// measures the caller's pace again, doubles after each lost window, so that the probes of a
/// machine that stays busy cost ever less; after a won window it starts again from one
/// window, and after 64 won windows in a row one window alone measures the pace again (on a
/// machine that became busy, a pace measured when it was free would flatter the caller).
///
/// The comparison assumes that a chunk of one job costs about what a chunk of the next costs:
/// true of a loop that repeats the same jobs (evaluation steps, training updates), whose
/// windows hold the same mix of them.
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
    /// Winning team windows between two stretches alone that measure the caller's own pace
    /// again (on a machine that stays free they cost some 1.5 % of the jobs, at half speed).
    static constexpr int windows_between_references = 64;
    /// How far (seconds) a window may fall behind the caller's pace alone before it ends, lost.
    static constexpr double max_lag = 1e-3;

    /// Whether the next job runs on the team; counts the job when it does not.
    bool next_on_team() {
        if (serial_left_ == 0) return true;
        --serial_left_;
        return false;
    }

    /// Records a job the team ran: `wall` seconds from the end of the job before to the end
    /// of this one, for its `chunks`, of which the caller ran `own_chunks`.
    void record_team(double wall, int own_chunks, int chunks) {
        team_wall_ += wall;
        chunks_ += chunks;
        others_chunks_ += chunks - own_chunks;
        // seconds the window is behind the caller's pace alone (< 0: ahead); one already
        // behind by more than a stall ends there: on a busy machine a losing window would
        // otherwise cost a time slice in most of its jobs
        const double lag = team_wall_ - alone_seconds_per_chunk_ * static_cast<double>(chunks_);
        if (++judged_ < window && !(has_pace_ && lag > max_lag)) return;
        // workers with the caller's share of the cores would run (threads - 1) / threads of
        // the chunks; a quarter of that says they were mostly off a core
        const bool starved = 4.0 * threads_ * others_chunks_ < (threads_ - 1.0) * chunks_;
        if (starved || (has_pace_ && lag >= 0)) {
            serial_left_ = serial_stretch_;
            serial_stretch_ = std::min(2 * serial_stretch_, max_serial_jobs);
            won_ = 0;
        } else {
            serial_stretch_ = window;
            if (++won_ >= windows_between_references) {
                serial_left_ = window;
                won_ = 0;
            }
        }
        team_wall_ = 0;
        chunks_ = others_chunks_ = 0;
        judged_ = 0;
    }

    /// Records a job the caller ran alone: `wall` seconds from the end of the job before to
    /// the end of this one, for its `chunks`. A stretch alone ends with the caller's pace
    /// measured again.
    void record_alone(double wall, int chunks) {
        alone_wall_ += wall;
        alone_chunks_ += chunks;
        if (serial_left_ > 0) return;
        if (alone_chunks_ > 0) {
            alone_seconds_per_chunk_ = alone_wall_ / static_cast<double>(alone_chunks_);
            has_pace_ = true;
        }
        alone_wall_ = 0;
        alone_chunks_ = 0;
    }

    /// Jobs still to run on the caller alone before the team is tried again.
    int serial_left() const { return serial_left_; }

    /// Wall seconds per chunk of the caller's last stretch alone (the gate starts with one).
    double alone_seconds_per_chunk() const { return alone_seconds_per_chunk_; }

private:
    int threads_;
    double team_wall_ = 0;         // the window's team jobs so far: wall seconds
    long long chunks_ = 0;         // the window's chunks so far
    long long others_chunks_ = 0;  // those the workers ran
    int judged_ = 0;               // team jobs recorded in the window so far
    int won_ = 0;                  // team windows won since the last stretch alone
    double alone_wall_ = 0;        // the stretch alone so far: wall seconds
    long long alone_chunks_ = 0;   // and chunks
    double alone_seconds_per_chunk_ = 0;  // of the last stretch alone
    bool has_pace_ = false;               // whether one was measured
    int serial_left_ = window;            // starts alone, to measure the caller's pace
    int serial_stretch_ = window;  // the caller-alone stretch after the next losing window
};

}  // namespace maskrl::detail
