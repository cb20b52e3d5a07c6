#!/usr/bin/env python3
"""Where a build's time went, from ninja's own log: the seconds of each step, summed per target,
and the slowest steps. The build must have run from scratch in BUILD_DIR (ninja keeps the last
run of each step), for example

    rm -rf build && bash scripts/run-tests.sh && scripts/build-times.py build

The seconds are each step's wall time as ninja saw it: with several steps in parallel on two
cores they add up to more than the build's wall time.
"""
import argparse
import collections
import os
import re
import sys


def read_log(path):
    steps = {}
    with open(path) as f:
        header = f.readline()
        if not header.startswith("# ninja log"):
            sys.exit(f"build-times: {path} is not a ninja log")
        for line in f:
            fields = line.rstrip("\n").split("\t")
            if len(fields) < 4:
                continue
            start, end, output = int(fields[0]), int(fields[1]), fields[3]
            steps[output] = (start, end)  # the last run of each output wins
    return steps


def target_of(output):
    m = re.search(r"CMakeFiles/([^/]+)\.dir/", output)
    return m.group(1) if m else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("build", help="the build folder (with .ninja_log)")
    ap.add_argument("--top", type=int, default=10, help="how many of the slowest steps")
    a = ap.parse_args()
    steps = read_log(os.path.join(a.build, ".ninja_log"))
    if not steps:
        sys.exit("build-times: the log has no steps")
    wall = (max(e for _, e in steps.values()) - min(s for s, _ in steps.values())) / 1000
    per_target = collections.defaultdict(lambda: [0.0, 0])
    for output, (s, e) in steps.items():
        t = target_of(output)
        if t and output.endswith(".o"):
            per_target[t][0] += (e - s) / 1000
            per_target[t][1] += 1
    print(f"build: {wall:.0f} s from the first step's start to the last step's end\n")
    print("| target | compile steps | seconds (summed) |\n|---|---|---|")
    for t, (sec, n) in sorted(per_target.items(), key=lambda kv: -kv[1][0]):
        print(f"| `{t}` | {n} | {sec:.0f} |")
    print(f"\n| slowest step | seconds |\n|---|---|")
    slow = sorted(((e - s) / 1000, o) for o, (s, e) in steps.items() if o.endswith(".o"))
    for sec, o in reversed(slow[-a.top:]):
        print(f"| `{o}` | {sec:.0f} |")


if __name__ == "__main__":
    main()
