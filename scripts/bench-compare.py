#!/usr/bin/env python3
"""Runs two maskrl-bench builds side by side (before / after a change) and reports, for each
benchmark, both medians over the rounds and the median of the after / before ratios taken
within each round. Each benchmark runs as its own process, the two builds alternating first
from round to round, so that a shared machine's drift falls on both alike.

    scripts/bench-compare.py --before OLD/maskrl-bench --after build/bench/maskrl-bench \
        --rounds 3 'nav/step/advanced' 'ppo/update/masked' 'ppo/train/paper'

With --suffix, one build's benchmark NAME (before) is compared with NAME+SUFFIX (after), e.g.
the float32 and bf16 cases:

    scripts/bench-compare.py --after build/bench/maskrl-bench --suffix=-bf16 \
        --rounds 3 'gemm/ceiling' 'ppo/train/paper'
"""
import argparse
import statistics
import subprocess
import xml.etree.ElementTree as ET


def mean_ns(bench, name, samples):
    out = subprocess.run([bench, name, "--reporter", "xml", "--benchmark-samples", str(samples)],
                         check=True, capture_output=True, text=True).stdout
    for r in ET.fromstring(out).iter("BenchmarkResults"):
        if r.get("name") == name:
            return float(r.find("mean").get("value"))
    raise SystemExit(f"{bench}: no benchmark named {name}")


def fmt(ns):
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--before", help="maskrl-bench built before the change (default: --after)")
    p.add_argument("--after", required=True, help="maskrl-bench built after the change")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--samples", type=int, default=5, help="Catch2 samples per run")
    p.add_argument("--suffix", default="",
                   help="compare NAME (before) with NAME+SUFFIX (after), in the same build")
    p.add_argument("benchmarks", nargs="+", help="benchmark names")
    a = p.parse_args()
    if a.before is None:
        if not a.suffix:
            p.error("--before is needed unless --suffix compares two benchmarks of one build")
        a.before = a.after
    print("| benchmark | before (median) | after (median) | after / before (median, min, max) |")
    print("|---|---|---|---|")
    for name in a.benchmarks:
        before, after, ratios = [], [], []
        for r in range(a.rounds):
            order = [("b", a.before), ("a", a.after)] if r % 2 == 0 else [("a", a.after), ("b", a.before)]
            got = {tag: mean_ns(bench, name + (a.suffix if tag == "a" else ""), a.samples)
                   for tag, bench in order}
            before.append(got["b"])
            after.append(got["a"])
            ratios.append(got["a"] / got["b"])
        shown = f"{name}` / `{name}{a.suffix}" if a.suffix else name
        print(f"| `{shown}` | {fmt(statistics.median(before))} | {fmt(statistics.median(after))} | "
              f"{statistics.median(ratios):.3f} ({min(ratios):.3f}, {max(ratios):.3f}) |", flush=True)


if __name__ == "__main__":
    main()
