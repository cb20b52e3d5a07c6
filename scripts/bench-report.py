#!/usr/bin/env python3
"""Runs maskrl-bench several rounds and reports every benchmark's median and spread.

Each round runs the groups below one after another (Catch2's XML reporter), so the ratios the
issue asks for (masked / unmasked, ...) are taken pairwise within a round and then summarised:
on a shared machine, a ratio from the same round is far steadier than absolute times.

    scripts/bench-report.py --bench build/bench/maskrl-bench --rounds 5 --out docs/bench
writes bench.json (every round's means) and bench.md (the tables for docs/BENCHMARKS.md).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

GROUPS = [
    # (filters, extra Catch2 arguments)
    ("dist/*,mlp/*,gemm/*,adam/*,nav/*,mask/*,policy/*", ["--benchmark-samples", "30"]),
    ("ppo/update/*", ["--benchmark-samples", "3", "--benchmark-warmup-time", "0"]),
    ("ppo/train/*", ["--benchmark-samples", "3", "--benchmark-warmup-time", "0"]),
    ("scale/*", ["--benchmark-samples", "3", "--benchmark-warmup-time", "0"]),
]

# groups run as separate processes pair by pair
PAIRED = {
    "ppo/update/*": [("ppo/update/masked", "ppo/update/unmasked"),
                     ("ppo/update/masked-small", "ppo/update/unmasked-small")],
}

# (label, numerator, denominator)
RATIOS = [
    ("update masked / unmasked (paper networks)", "ppo/update/masked", "ppo/update/unmasked"),
    ("update masked / unmasked ([64, 64])", "ppo/update/masked-small", "ppo/update/unmasked-small"),
    ("train masked / unmasked ([64, 64], paper settings)", "ppo/train/small", "ppo/train/small-unmasked"),
    ("sampling masked / unmasked", "dist/sample/masked", "dist/sample/unmasked"),
    ("one action masked / unmasked ([64, 64])", "policy/act/masked-small", "policy/act/unmasked-small"),
    ("ppo/train/paper: 1 thread / every core", "ppo/train/paper-1thread", "ppo/train/paper"),
    ("gemm ceiling: 1 thread / every core", "gemm/ceiling", "gemm/ceiling-team"),
    ("gemm ceiling: Eigen's threads / maskrl's team", "gemm/ceiling-eigen-threads", "gemm/ceiling-team"),
    ("Adam: 1 thread / every core", "adam/paper-critic", "adam/paper-critic-team"),
    # bf16 (oneDNN) against float32, each pair from the same round
    ("gemm ceiling: bf16 / float32 (1 thread)", "gemm/ceiling-bf16", "gemm/ceiling"),
    ("critic forward: bf16 / float32 (1 thread)", "mlp/forward/paper-critic-bf16", "mlp/forward/paper-critic"),
    ("critic backward: bf16 / float32 (1 thread)", "mlp/backward/paper-critic-bf16", "mlp/backward/paper-critic"),
    ("train, paper networks: bf16 / float32", "ppo/train/paper-bf16", "ppo/train/paper"),
    ("train, [64, 64]: bf16 / float32", "ppo/train/small-bf16", "ppo/train/small"),
]

# one bf16 iteration and one float32 iteration taken apart by the trainer's own clocks
BREAKDOWN = "ppo/breakdown/*"
BREAKDOWN_PARTS = ["collection-steps", "collection-value-pass", "update-products", "update-adam",
                   "update-rest", "total"]

GEMM_FLOP = 2.0 * 1024 * 2048 * 64
ACTOR = [48, 1024, 512, 256, 5]
CRITIC = [48, 2048, 1024, 512, 1]


def forward_flop(sizes, batch=64):
    return sum(2.0 * a * b * batch for a, b in zip(sizes, sizes[1:]))


def backward_flop(sizes, batch=64):
    # weight gradients of every layer, input gradients of every layer but the first
    layers = list(zip(sizes, sizes[1:]))
    return sum(2.0 * a * b * batch for a, b in layers) + sum(2.0 * a * b * batch for a, b in layers[1:])


def run_group(bench, filters, extra, env):
    cmd = [bench, filters, "-r", "xml"] + extra
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if out.returncode != 0:
        sys.exit(f"bench-report: {' '.join(cmd)} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    root = ET.fromstring(out.stdout)
    means = {}
    for r in root.iter("BenchmarkResults"):
        means[r.get("name")] = float(r.find("mean").get("value"))  # nanoseconds
    return means


def run_breakdown(bench, env):
    """The "breakdown CASE PART SECONDS SHARE" lines the ppo/breakdown/* cases print."""
    out = subprocess.run([bench, BREAKDOWN], capture_output=True, text=True, env=env)
    if out.returncode != 0:
        sys.exit(f"bench-report: {bench} {BREAKDOWN} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    parts = {}
    for line in out.stderr.splitlines():
        fields = line.split()
        if len(fields) == 5 and fields[0] == "breakdown":
            parts.setdefault(fields[1], {})[fields[2]] = float(fields[3])
    return parts


def fmt_time(ns):
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", default="build/bench/maskrl-bench")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", default="bench-results")
    ap.add_argument("--groups", default="all", help="comma-separated group numbers (0-3) or all")
    ap.add_argument("--no-breakdown", action="store_true", help="skip the ppo/breakdown/* cases")
    args = ap.parse_args()
    if args.rounds < 1 or args.rounds > 100:
        sys.exit(f"bench-report: --rounds {args.rounds} is out of range 1..100")
    if not os.access(args.bench, os.X_OK):
        sys.exit(f"bench-report: --bench {args.bench} is not an executable")
    groups = GROUPS if args.groups == "all" else [GROUPS[int(g)] for g in args.groups.split(",")]
    os.makedirs(args.out, exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    rounds = []
    breakdowns = []
    t0 = time.time()
    for k in range(args.rounds):
        means = {}
        for filters, extra in groups:
            if filters in PAIRED:
                # each pair in turn, and the order within pairs alternating by round, so
                # neither side of a ratio always runs first
                for a, b in PAIRED[filters]:
                    for name in ((a, b) if k % 2 == 0 else (b, a)):
                        means.update(run_group(args.bench, name, extra, env))
            else:
                means.update(run_group(args.bench, filters, extra, env))
        rounds.append(means)
        if not args.no_breakdown:
            breakdowns.append(run_breakdown(args.bench, env))
        done = k + 1
        eta = (time.time() - t0) / done * (args.rounds - done)
        print(f"round {done}/{args.rounds} done, {time.time() - t0:.0f} s, eta {eta:.0f} s", file=sys.stderr)
        with open(os.path.join(args.out, "bench.json"), "w") as f:
            json.dump({"rounds": rounds, "breakdowns": breakdowns}, f, indent=1)

    names = list(rounds[0].keys())
    med = {n: statistics.median(r[n] for r in rounds if n in r) for n in names}
    lines = ["| benchmark | median | min | max | derived |", "|---|---|---|---|---|"]
    derived = {}
    if "gemm/ceiling" in med:
        ceiling = GEMM_FLOP / med["gemm/ceiling"]  # GFLOP/s (FLOP per ns)
        derived["gemm/ceiling"] = f"{ceiling:.0f} GFLOP/s"
        for name, flop in (("mlp/forward/paper-actor", forward_flop(ACTOR)),
                           ("mlp/forward/paper-critic", forward_flop(CRITIC)),
                           ("mlp/backward/paper-critic", backward_flop(CRITIC))):
            if name in med:
                rate = flop / med[name]
                derived[name] = f"{flop / 1e6:.0f} MFLOP: {rate:.0f} GFLOP/s, {100 * rate / ceiling:.0f} % of the ceiling"
    if "gemm/ceiling-eigen-threads" in med:
        derived["gemm/ceiling-eigen-threads"] = f"{GEMM_FLOP / med['gemm/ceiling-eigen-threads']:.0f} GFLOP/s"
    if "gemm/ceiling-team" in med:
        team_ceiling = GEMM_FLOP / med["gemm/ceiling-team"]
        derived["gemm/ceiling-team"] = f"{team_ceiling:.0f} GFLOP/s"
        for name, flop in (("mlp/forward/paper-critic-team", forward_flop(CRITIC)),
                           ("mlp/backward/paper-critic-team", backward_flop(CRITIC))):
            if name in med:
                rate = flop / med[name]
                derived[name] = f"{rate:.0f} GFLOP/s, {100 * rate / team_ceiling:.0f} % of the team ceiling"
    if "gemm/ceiling-bf16" in med:
        derived["gemm/ceiling-bf16"] = f"{GEMM_FLOP / med['gemm/ceiling-bf16']:.0f} GFLOP/s"
    for name, flop in (("mlp/forward/paper-critic-bf16", forward_flop(CRITIC)),
                       ("mlp/backward/paper-critic-bf16", backward_flop(CRITIC))):
        if name in med:
            derived[name] = f"{flop / med[name]:.0f} GFLOP/s"
    for name in names:
        steps = {"ppo/train/paper": 2048, "ppo/train/paper-1thread": 2048, "ppo/train/small": 2048,
                 "ppo/train/small-unmasked": 2048, "ppo/train/quick": 8192,
                 "ppo/train/paper-bf16": 2048, "ppo/train/small-bf16": 2048}.get(name)
        if name.startswith("scale/steps/"):
            steps = int(name.split("/")[-1])
        elif name.startswith("scale/"):
            steps = 2048
        if steps:
            derived[name] = f"{steps * 1e9 / med[name]:,.0f} env steps/s"
    if "mask/advanced" in med and "ppo/train/quick" in med:
        share = med["mask/advanced"] / (med["ppo/train/quick"] / 8192)
        derived["mask/advanced"] = f"{100 * share:.2f} % of a quick-preset training step"
    for n in names:
        vals = [r[n] for r in rounds if n in r]
        lines.append(f"| `{n}` | {fmt_time(med[n])} | {fmt_time(min(vals))} | {fmt_time(max(vals))} | {derived.get(n, '')} |")
    lines += ["", "| ratio (pairwise within a round) | median | min | max |", "|---|---|---|---|"]
    for label, a, b in RATIOS:
        if a in med and b in med:
            rs = [r[a] / r[b] for r in rounds if a in r and b in r]
            lines.append(f"| {label} | {statistics.median(rs):.3f} | {min(rs):.3f} | {max(rs):.3f} |")
    cases = sorted({c for b in breakdowns for c in b})
    if cases:
        lines += ["", "| one iteration, seconds (median over rounds) | " + " | ".join(f"`{c}`" for c in cases) + " |",
                  "|---|" + "---|" * len(cases)]
        for part in BREAKDOWN_PARTS:
            cells = []
            for c in cases:
                vals = [b[c][part] for b in breakdowns if c in b and part in b[c]]
                totals = [b[c]["total"] for b in breakdowns if c in b and "total" in b[c]]
                if vals:
                    share = statistics.median(vals) / statistics.median(totals) if totals else 0
                    cells.append(f"{statistics.median(vals):.3f} ({100 * share:.0f} %)")
                else:
                    cells.append("")
            lines.append(f"| {part} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    with open(os.path.join(args.out, "bench.md"), "w") as f:
        f.write(f"{args.rounds} rounds, {time.time() - t0:.0f} s\n\n" + text)
    print(text)


if __name__ == "__main__":
    main()
