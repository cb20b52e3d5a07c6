#!/usr/bin/env python3
"""Tables the runs of scripts/harvest-comparison.sh: for each map and regime, over its seeds,
the final return (mean of the last 10 episodes; for `removed`, of the evaluation without the
mask), the share of the budget at which the mean of 10 episodes first reached 40, the mean
approx_kl and the invalid actions per episode. Usage: harvest-summary.py ROOT"""
import json
import pathlib
import statistics
import sys


def cell(values, digits=1, percent=False):
    if not values:
        return "-"
    scale = 100 if percent else 1
    mean = statistics.mean(values) * scale
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {statistics.stdev(values) * scale:.{digits}f}"


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: harvest-summary.py ROOT")
    root = pathlib.Path(sys.argv[1])
    rows = {}
    for path in sorted(root.glob("map*/*/seed*/result.json")):
        r = json.loads(path.read_text())
        name = r["regime"] + ("" if r["penalty"] is None else f" {r['penalty']:g}")
        rows.setdefault((r["map"], name), []).append(r)
    if not rows:
        sys.exit(f"harvest-summary.py: no result.json under {root}")
    print("| map | regime | seeds | steps | final return | first 40 (% of steps) | "
          "approx_kl | invalid / episode | wall s / run |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (size, name), runs in sorted(rows.items()):
        reached = [r["first_fraction_return_40"] for r in runs
                   if r["first_fraction_return_40"] is not None]
        first = cell(reached, 0, percent=True)
        if len(reached) < len(runs):
            first += f" ({len(reached)} of {len(runs)} reached)"
        steps = sorted({r["steps"] for r in runs})
        print(f"| {size}x{size} | {name} | {len(runs)} | {'/'.join(map(str, steps))} | "
              f"{cell([r['final_return'] for r in runs])} | {first} | "
              f"{cell([r['approx_kl'] for r in runs], 4)} | "
              f"{cell([r['invalid_per_episode'] for r in runs])} | "
              f"{cell([r['train_seconds'] for r in runs], 0)} |")


if __name__ == "__main__":
    main()
