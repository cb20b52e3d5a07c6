#!/usr/bin/env python3
"""Recovers each training episode's return and length from a training log's rolling means, and
counts per curriculum stage the episodes that ran to the step limit at almost no cost: the
robot stood still (or pushed against something no sensor reports) facing the target, where the
authors' training reward pays exactly 0 a step at the start distance and 1 - d closer in.

Reads maskrl-nav's train.csv (or train.csv.part) and the authors' TensorBoard export
(authors-training-log.csv) alike: both log, once per 2 048-step update, the episodes so far
and the mean return and length over the last WINDOW finished episodes (SB3's and
maskrl-nav's --rolling-window, both 100). An update where one episode ended gives that
episode exactly; where k ended, their mean (k > 1 only with short episodes, never at the step
limit). A counter that falls (a run resumed from a checkpoint written before checkpoints kept
the rolling window restarted it) starts the reconstruction afresh.

Usage: idle-episodes.py LOG [LOG...] [--window 100] [--limit 16384] [--cost 500] [--list]"""
import argparse
import csv
import sys
from collections import Counter, deque

COLUMNS = {  # ours, the authors'
    "step": ("total_steps", "step"),
    "episodes": ("episodes", "episodes"),
    "reward": ("ep_reward_mean", "ep_rew_mean"),
    "length": ("ep_length_mean", "ep_len_mean"),
}


def column(header, name):
    for candidate in COLUMNS[name]:
        if candidate in header:
            return candidate
    sys.exit(f"idle-episodes.py: no column {' or '.join(COLUMNS[name])} in the log")


def episodes(path, window):
    """(step, stage, return, length, ended together) for each episode, in order."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        names = {k: column(reader.fieldnames, k) for k in COLUMNS}
        rows = list(reader)
    recent, seen, out = deque(), 0, []
    for r in rows:
        try:
            n = int(float(r[names["episodes"]]))
            mean_return = float(r[names["reward"]])
            mean_length = float(r[names["length"]])
        except ValueError:
            continue  # no episode finished yet (empty or nan means)
        if n < seen:  # a resumed run: its window starts empty
            seen, recent = 0, deque()
        k = n - seen
        if k <= 0:
            continue
        in_window = min(n, window)
        while len(recent) > in_window - k:
            recent.popleft()
        each_return = (mean_return * in_window - sum(e[0] for e in recent)) / k
        each_length = (mean_length * in_window - sum(e[1] for e in recent)) / k
        for _ in range(k):
            recent.append((each_return, each_length))
            out.append((int(float(r[names["step"]])), int(float(r["stage"])), each_return,
                        each_length, k))
        seen = n
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("logs", nargs="+")
    p.add_argument("--window", type=int, default=100, help="episodes in the rolling means")
    p.add_argument("--limit", type=int, default=16384, help="the training step limit")
    p.add_argument("--cost", type=float, default=500.0,
                   help="an episode at the step limit is idle when its return is above -COST")
    p.add_argument("--list", action="store_true", help="print every idle episode")
    a = p.parse_args()
    for path in a.logs:
        eps = episodes(path, a.window)
        total, at_limit, idle = Counter(), Counter(), Counter()
        for step, stage, ret, length, _ in eps:
            total[stage] += 1
            if length >= a.limit - 0.5:
                at_limit[stage] += 1
                if ret > -a.cost:
                    idle[stage] += 1
                    if a.list:
                        print(f"{path}: stage {stage}, ended at step {step}: return {ret:.1f}")
        print(f"{path}: {len(eps)} episodes, {sum(at_limit.values())} at the step limit, "
              f"{sum(idle.values())} of them idle (return above -{a.cost:g})")
        for stage in sorted(total):
            print(f"  stage {stage}: {total[stage]} episodes, {at_limit[stage]} at the limit, "
                  f"{idle[stage]} idle")


if __name__ == "__main__":
    main()
