#!/usr/bin/env python3
"""Tables the runs of scripts/harvest-comparison.sh: for each map and regime, over its seeds,
the final return (mean of the last 10 episodes; for `removed`, of the evaluation without the
mask: a removed run's own, or else the masking run's of the same seed, which trained the same
bits), the share of the budget at which the mean of 10 episodes first reached 40, the mean
approx_kl and the invalid actions per episode. With --svg DIR, also one chart per map in DIR
(harvest-<M>x<M>.svg): each regime's mean of 10 consecutive episode returns against steps,
averaged over its seeds (from each run's episodes.csv).
Usage: harvest-summary.py ROOT [--svg DIR]"""
import bisect
import csv
import json
import pathlib
import statistics
import sys

COLOURS = ["#08519c", "#e6550d", "#31a354", "#756bb1", "#636363", "#d6616b", "#8c6d31"]


def cell(values, digits=1, percent=False):
    if not values:
        return "-"
    scale = 100 if percent else 1
    mean = statistics.mean(values) * scale
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {statistics.stdev(values) * scale:.{digits}f}"


def rolling_curve(csv_path, window=10):
    """(steps, mean of the last `window` returns) at each episode's end from the window-th."""
    with open(csv_path, newline="") as f:
        rows = [(int(r["end_step"]), float(r["return"])) for r in csv.DictReader(f)]
    steps, means = [], []
    for i in range(window - 1, len(rows)):
        steps.append(rows[i][0])
        means.append(sum(r for _, r in rows[i - window + 1:i + 1]) / window)
    return steps, means


def value_at(curve, step):
    """The curve's last value at or before `step` (None before its first point)."""
    steps, means = curve
    i = bisect.bisect_right(steps, step) - 1
    return means[i] if i >= 0 else None


def chart(size, regimes, budget):
    """One SVG: a line per regime, the mean over its seeds on a grid of 200 steps."""
    w, h, left, right, top, bottom = 720, 380, 60, 170, 40, 50
    pw, ph = w - left - right, h - top - bottom
    highest = max(m for curves in regimes.values() for c in curves for m in c[1])
    y_max = max(50.0, 10.0 * -(-highest // 10))  # ticks every 10
    grid = [budget * k / 200 for k in range(201)]
    x_tick = 100_000 if budget >= 200_000 else budget / 5
    out = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' "
           "font-family='sans-serif' font-size='12'>",
           "<rect width='100%' height='100%' fill='white'/>",
           f"<text x='{left + pw / 2}' y='22' text-anchor='middle' font-size='15'>harvest "
           f"{size}x{size}: mean return of 10 episodes (mean over seeds)</text>",
           f"<rect x='{left}' y='{top}' width='{pw}' height='{ph}' fill='none' stroke='#888'/>"]
    for t in range(int(y_max // 10) + 1):
        yv = 10.0 * t
        y = top + ph - ph * yv / y_max
        out.append(f"<line x1='{left}' x2='{left + pw}' y1='{y}' y2='{y}' stroke='#eee'/>")
        out.append(f"<text x='{left - 6}' y='{y + 4}' text-anchor='end'>{yv:.0f}</text>")
    xv = 0.0
    while xv <= budget:
        x = left + pw * xv / budget
        out.append(f"<text x='{x}' y='{top + ph + 16}' text-anchor='middle'>{xv / 1e3:.0f}k"
                   "</text>")
        xv += x_tick
    out.append(f"<text x='{left + pw / 2}' y='{h - 10}' text-anchor='middle'>environment "
               "steps</text>")
    for k, (name, curves) in enumerate(sorted(regimes.items())):
        colour = COLOURS[k % len(COLOURS)]
        points = []
        for step in grid:
            values = [v for v in (value_at(c, step) for c in curves) if v is not None]
            if len(values) == len(curves):
                y = top + ph - ph * statistics.mean(values) / y_max
                points.append(f"{left + pw * step / budget:.1f},{y:.1f}")
        out.append(f"<polyline fill='none' stroke='{colour}' stroke-width='1.8' "
                   f"points='{' '.join(points)}'/>")
        out.append(f"<text x='{left + pw + 10}' y='{top + 16 + 18 * k}' fill='{colour}'>"
                   f"{name} ({len(curves)} seed{'s' if len(curves) > 1 else ''})</text>")
    out.append("</svg>")
    return "\n".join(out) + "\n"


REQUIRED = ("map", "regime", "penalty", "seed", "final_return", "approx_kl",
            "invalid_per_episode", "first_fraction_return_40", "steps", "train_seconds")


def read_result(path):
    """One run's result.json, or exit naming the file and what is wrong with it."""
    try:
        r = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        sys.exit(f"harvest-summary.py: {path}: not a readable JSON result ({e})")
    if not isinstance(r, dict):
        sys.exit(f"harvest-summary.py: {path}: expected a JSON object")
    missing = [k for k in REQUIRED if k not in r]
    if missing:
        sys.exit(f"harvest-summary.py: {path}: missing field(s) {', '.join(missing)} "
                 "(an unfinished or foreign run?)")
    return r


def main():
    args = sys.argv[1:]
    svg_dir = None
    if len(args) == 3 and args[1] == "--svg":
        svg_dir = pathlib.Path(args[2])
    elif len(args) != 1:
        sys.exit("usage: harvest-summary.py ROOT [--svg DIR]")
    root = pathlib.Path(args[0])
    rows = {}
    trained_removed = set()
    for path in sorted(root.glob("map*/*/seed*/result.json")):
        r = read_result(path)
        name = r["regime"] + ("" if r["penalty"] is None else f" {r['penalty']:g}")
        r["dir"] = path.parent
        rows.setdefault((r["map"], name), []).append(r)
        if r["regime"] == "removed":
            trained_removed.add((r["map"], r["seed"]))
    # `removed` trains as `masking` does, bit for bit: a masking run's evaluation without the
    # mask is the removed row of its seed wherever no removed run of its own exists
    for (size, name), runs in list(rows.items()):
        if name != "masking":
            continue
        for r in runs:
            unmasked = r.get("evaluation_without_mask")
            if unmasked is None or (size, r["seed"]) in trained_removed:
                continue
            derived = dict(r, regime="removed", final_return=unmasked["mean_return"],
                           invalid_per_episode=unmasked["invalid_per_episode"])
            rows.setdefault((size, "removed"), []).append(derived)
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
    if svg_dir is None:
        return
    svg_dir.mkdir(parents=True, exist_ok=True)
    for size in sorted({size for size, _ in rows}):
        regimes, budget = {}, 1
        for (s, name), runs in rows.items():
            if s != size:
                continue
            curves = [rolling_curve(r["dir"] / "episodes.csv") for r in runs
                      if (r["dir"] / "episodes.csv").exists()]
            if curves and all(c[0] for c in curves):
                regimes[name] = curves
            budget = max([budget] + [r["steps"] for r in runs])
        if regimes:
            path = svg_dir / f"harvest-{size}x{size}.svg"
            path.write_text(chart(size, regimes, budget))
            print(f"\n{path}: {len(regimes)} regimes")


if __name__ == "__main__":
    main()
