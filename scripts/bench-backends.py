#!/usr/bin/env python3
"""The products' two backends side by side: maskrl-bench (OpenBLAS through EIGEN_USE_BLAS) and
maskrl-bench-eigen (Eigen's own kernels), the same benchmarks under the same names.

Each round runs every group once on each backend, the order of the two alternating from round
to round, so that each OpenBLAS / Eigen ratio is taken within one round on the same machine
state. Prints the medians (with the smallest and largest round) as Markdown tables and writes
every round's means to --out/backends.json.

    scripts/bench-backends.py --build build --rounds 3 --out runs/bench-backends
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import xml.etree.ElementTree as ET

GROUPS = [
    ("gemm/ceiling,gemm/ceiling-team,mlp/forward/paper-actor,mlp/forward/paper-critic,"
     "mlp/backward/paper-critic,mlp/forward/paper-critic-team,mlp/backward/paper-critic-team",
     ["--benchmark-samples", "20"]),
    ("ppo/update/masked,ppo/update/unmasked,ppo/update/masked-small,ppo/update/unmasked-small",
     ["--benchmark-samples", "3", "--benchmark-warmup-time", "0"]),
    ("ppo/train/paper,ppo/train/paper-1thread,ppo/train/small,ppo/train/small-unmasked",
     ["--benchmark-samples", "3", "--benchmark-warmup-time", "0"]),
]
GEMM_FLOP = 2.0 * 1024 * 2048 * 64
STEPS = {"ppo/train/paper": 2048, "ppo/train/paper-1thread": 2048, "ppo/train/small": 2048,
         "ppo/train/small-unmasked": 2048}
RATIOS = [("update masked / unmasked (paper networks)", "ppo/update/masked", "ppo/update/unmasked"),
          ("update masked / unmasked ([64, 64])", "ppo/update/masked-small",
           "ppo/update/unmasked-small"),
          ("train masked / unmasked ([64, 64])", "ppo/train/small", "ppo/train/small-unmasked"),
          ("ppo/train/paper: 1 thread / 2 threads", "ppo/train/paper-1thread", "ppo/train/paper")]


def run(bench, filters, extra):
    cmd = [bench, filters, "-r", "xml"] + extra
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"bench-backends: {' '.join(cmd)} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    return {r.get("name"): float(r.find("mean").get("value"))
            for r in ET.fromstring(out.stdout).iter("BenchmarkResults")}


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def fmt(ns):
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"


def spread(values):
    return statistics.median(values), min(values), max(values)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default="build", help="the build folder (bench/ inside)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default="runs/bench-backends")
    a = ap.parse_args()
    if a.rounds < 1:
        sys.exit("bench-backends: --rounds must be at least 1")
    benches = {"openblas": os.path.join(a.build, "bench", "maskrl-bench"),
               "eigen": os.path.join(a.build, "bench", "maskrl-bench-eigen")}
    for name, path in benches.items():
        if not os.access(path, os.X_OK):
            sys.exit(f"bench-backends: {path} ({name}) not found: build maskrl-bench and "
                     "maskrl-bench-eigen (OpenBLAS must be found at configure time)")
    rounds = []
    for r in range(a.rounds):
        order = ["openblas", "eigen"] if r % 2 == 0 else ["eigen", "openblas"]
        means = {"openblas": {}, "eigen": {}}
        for g, (filters, extra) in enumerate(GROUPS):
            for backend in order:
                print(f"round {r + 1}/{a.rounds}, group {g + 1}/{len(GROUPS)}: {backend}",
                      file=sys.stderr, flush=True)
                means[backend].update(run(benches[backend], filters, extra))
        rounds.append(means)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "backends.json"), "w") as f:
        json.dump({"cpu": cpu_name(), "rounds": rounds}, f, indent=1)

    names = [n for n in rounds[0]["eigen"] if n in rounds[0]["openblas"]]
    print(f"CPU: {cpu_name()}; {a.rounds} rounds; medians (smallest and largest round)\n")
    print("| benchmark | Eigen | OpenBLAS | Eigen / OpenBLAS (speed-up) | derived (OpenBLAS) |")
    print("|---|---|---|---|---|")
    for n in names:
        e = spread([rd["eigen"][n] for rd in rounds])
        o = spread([rd["openblas"][n] for rd in rounds])
        ratio = spread([rd["eigen"][n] / rd["openblas"][n] for rd in rounds])
        derived = ""
        if n in STEPS:
            derived = (f"{STEPS[n] / (o[0] / 1e9):,.0f} env steps/s "
                       f"(Eigen {STEPS[n] / (e[0] / 1e9):,.0f})")
        elif n.startswith("gemm/"):
            derived = f"{GEMM_FLOP / o[0]:.1f} GFLOP/s (Eigen {GEMM_FLOP / e[0]:.1f})"
        print(f"| `{n}` | {fmt(e[0])} | {fmt(o[0])} | {ratio[0]:.2f} "
              f"({ratio[1]:.2f} to {ratio[2]:.2f}) | {derived} |")
    print("\n| ratio (within a round) | Eigen | OpenBLAS |")
    print("|---|---|---|")
    for label, num, den in RATIOS:
        cells = []
        for backend in ("eigen", "openblas"):
            v = spread([rd[backend][num] / rd[backend][den] for rd in rounds])
            cells.append(f"{v[0]:.3f} ({v[1]:.3f} to {v[2]:.3f})")
        print(f"| {label} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
