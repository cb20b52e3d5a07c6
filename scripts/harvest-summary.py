#!/usr/bin/env python3
"""Tables the runs of scripts/harvest-comparison.sh: for each map and regime, over its seeds,
the final return (mean of the last 10 episodes; for `removed`, of the evaluation without the
mask: a removed run's own, or else the masking run's of the same seed, which trained the same
bits), the share of the budget (the --steps asked for, 500 000 by default; a run trains whole
rollouts, 501 760 steps) at which the mean of 10 episodes first reached 40, the mean approx_kl
and the invalid actions per episode. A cell with several seeds reads "mean ± sample standard
deviation" (n - 1 in the denominator). With --svg DIR, also one chart per map in DIR
(harvest-<M>x<M>.svg): each trained regime's mean of 10 consecutive episode returns against
steps, averaged over its seeds (from each run's episodes.csv); `removed` has no line, its
training being masking's.

ROOT holds one folder per run, ROOT/map<M>/<regime>/seed<S>/ (the regime's folder name has
its penalty, e.g. penalty-0.1). A folder whose name disagrees with its result.json, two runs
of the same map, regime and seed, runs of one row trained with different settings, and a
result or episode log that is not a finished run's are refused, naming the file."""
import argparse
import bisect
import csv
import json
import math
import pathlib
import re
import statistics
import sys

# one colour per regime, the same on every chart
COLOURS = {"masking": "#08519c", "naive": "#e6550d", "penalty 0": "#31a354",
           "penalty -0.01": "#756bb1", "penalty -0.1": "#636363", "penalty -1": "#d6616b"}
OTHER_COLOURS = ["#8c6d31", "#17becf", "#bcbd22"]
# what a row's runs must share beside map and regime (the threads change no bit)
SETTINGS = ("network", "normalize_observations", "per_component_ratio", "policy_head_gain")
THREAD_SETTINGS = ("learner_threads", "env_threads")
FOLDER = re.compile(r"map(\d+)/([^/]+)/seed(\d+)$")


def fail(message):
    sys.exit(f"harvest-summary.py: {message}")


def cell(values, digits=1, percent=False):
    if not values:
        return "-"
    scale = 100 if percent else 1
    mean = statistics.mean(values) * scale
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {statistics.stdev(values) * scale:.{digits}f}"


def finite_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value)


def rolling_curve(csv_path, steps, window=10):
    """(steps, mean of the last `window` returns) at each episode's end from the window-th,
    from a run of `steps` steps; exits naming the file and row on a log that is not a whole
    run's (unreadable, non-finite, steps not rising, too few episodes, or ending early)."""
    rows = []
    try:
        with open(csv_path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or not {"end_step", "return"} <= set(reader.fieldnames):
                fail(f"{csv_path}: expected the columns end_step and return")
            for line, r in enumerate(reader, start=2):
                try:
                    end, ret = int(r["end_step"]), float(r["return"])
                except (TypeError, ValueError):
                    fail(f"{csv_path}, line {line}: end_step {r['end_step']!r} and return "
                         f"{r['return']!r} are not a whole step and a number")
                if not math.isfinite(ret):
                    fail(f"{csv_path}, line {line}: return {ret} is not finite")
                if rows and end <= rows[-1][0] or end < 1 or end > steps:
                    fail(f"{csv_path}, line {line}: end_step {end} does not follow "
                         f"{rows[-1][0] if rows else 0} within the run's {steps} steps")
                rows.append((end, ret))
    except OSError as e:
        fail(f"{csv_path}: not readable ({e})")
    if len(rows) < window:
        fail(f"{csv_path}: {len(rows)} episodes, fewer than the {window} a mean needs")
    # a whole run's last episode ends within one episode (at most 200 steps) of its end
    if rows[-1][0] < steps - 200:
        fail(f"{csv_path}: the last episode ends at step {rows[-1][0]} of {steps}: a log cut "
             "short?")
    ends, means = [], []
    for i in range(window - 1, len(rows)):
        ends.append(rows[i][0])
        means.append(sum(r for _, r in rows[i - window + 1:i + 1]) / window)
    return ends, means


def value_at(curve, step):
    """The curve's last value at or before `step` (None before its first point)."""
    steps, means = curve
    i = bisect.bisect_right(steps, step) - 1
    return means[i] if i >= 0 else None


def colour_of(name, others):
    if name in COLOURS:
        return COLOURS[name]
    return OTHER_COLOURS[others.index(name) % len(OTHER_COLOURS)]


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
    others = sorted(n for n in regimes if n not in COLOURS)
    for k, name in enumerate(sorted(regimes, key=regime_order)):
        curves = regimes[name]
        colour = colour_of(name, others)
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
            "invalid_per_episode", "first_fraction_return_40", "steps", "train_seconds", "ppo")
NUMBERS = ("final_return", "approx_kl", "invalid_per_episode", "train_seconds")


def read_result(path):
    """One run's result.json, or exit naming the file and what is wrong with it."""
    try:
        r = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        fail(f"{path}: not a readable JSON result ({e})")
    if not isinstance(r, dict):
        fail(f"{path}: expected a JSON object")
    missing = [k for k in REQUIRED if k not in r]
    if missing:
        fail(f"{path}: missing field(s) {', '.join(missing)} (an unfinished or foreign run?)")
    for key in NUMBERS:
        if not finite_number(r[key]):
            fail(f"{path}: field '{key}' = {json.dumps(r[key])}: expected a finite number")
    for key in ("map", "seed", "steps"):
        if not isinstance(r[key], int) or isinstance(r[key], bool) or r[key] < 1:
            fail(f"{path}: field '{key}' = {json.dumps(r[key])}: expected a whole number >= 1")
    if r["regime"] not in ("masking", "naive", "penalty", "removed"):
        fail(f"{path}: field 'regime' = {json.dumps(r['regime'])}: expected masking, naive, "
             "penalty or removed")
    if (r["penalty"] is None) != (r["regime"] != "penalty") or \
            (r["penalty"] is not None and not finite_number(r["penalty"])):
        fail(f"{path}: field 'penalty' = {json.dumps(r['penalty'])}: expected a number for "
             "the penalty regime and null for the others")
    first = r["first_fraction_return_40"]
    if first is not None and not (finite_number(first) and first >= 0):
        fail(f"{path}: field 'first_fraction_return_40' = {json.dumps(first)}: expected null "
             "or a number >= 0")
    if not isinstance(r["ppo"], dict) or not finite_number(r["ppo"].get("lr_horizon")):
        fail(f"{path}: field 'ppo.lr_horizon' (the budget): expected a finite number")
    unmasked = r.get("evaluation_without_mask")
    if unmasked is not None:
        if not isinstance(unmasked, dict) or not all(
                finite_number(unmasked.get(k)) for k in ("mean_return", "invalid_per_episode")):
            fail(f"{path}: field 'evaluation_without_mask': expected an object with finite "
                 "mean_return and invalid_per_episode")
    return r


def regime_name(r):
    return r["regime"] + ("" if r["penalty"] is None else f" {r['penalty']:g}")


def regime_order(name):
    """masking, naive, the penalties from 0 down, removed; others after, by name."""
    fixed = {"masking": 0, "naive": 1, "removed": 3}
    if name in fixed:
        return (fixed[name], 0.0, name)
    if name.startswith("penalty "):
        return (2, -float(name.split()[1]), name)
    return (4, 0.0, name)


def settings_of(r):
    """What a run was trained with beside its map, regime and seed."""
    ppo = {k: v for k, v in r["ppo"].items() if k not in THREAD_SETTINGS}
    return {**{k: r.get(k) for k in SETTINGS}, "ppo": ppo}


def folder_agrees(folder, r):
    """Whether ROOT's `folder` (map<M>/<regime>/seed<S>) names the run `r` is."""
    match = FOLDER.fullmatch(folder)
    if match is None or int(match[1]) != r["map"] or int(match[3]) != r["seed"]:
        return False
    regime = match[2]
    if r["regime"] != "penalty":
        return regime == r["regime"]
    try:  # penalty-0.1, as harvest-comparison.sh names it from penalty:-0.1
        return regime.startswith("penalty") and float(regime[len("penalty"):]) == r["penalty"]
    except ValueError:
        return False


def collect(root):
    """{(map, regime name): [result, ...]} with each run's folder checked against its result."""
    rows, seen, first_of_row = {}, {}, {}
    for path in sorted(root.glob("map*/*/seed*/result.json")):
        folder = path.parent.relative_to(root).as_posix()
        r = read_result(path)
        name = regime_name(r)
        if not folder_agrees(folder, r):
            fail(f"{path}: a run of map {r['map']}, {name}, seed {r['seed']} in the folder "
                 f"{folder} (expected map{r['map']}/{name.replace(' ', '')}/seed{r['seed']}): "
                 "a copied or renamed folder?")
        key = (r["map"], name, r["seed"])
        if key in seen:
            fail(f"{path}: a second run of map {r['map']}, {name}, seed {r['seed']} "
                 f"(the first: {seen[key]})")
        seen[key] = path
        row = (r["map"], name)
        if row in first_of_row and settings_of(r) != settings_of(first_of_row[row]):
            fail(f"{path}: trained with other settings than {first_of_row[row]['dir']} "
                 "(network, observation normalisation, ratio, head gain or a PPO setting): "
                 "one row must hold one configuration")
        r["dir"] = path.parent
        first_of_row.setdefault(row, r)
        rows.setdefault(row, []).append(r)
    return rows


def main():
    parser = argparse.ArgumentParser(
        description="Tables (and with --svg charts) the runs of scripts/harvest-comparison.sh.")
    parser.add_argument("root", type=pathlib.Path, help="the comparison's folder, "
                        "ROOT/map<M>/<regime>/seed<S>/result.json")
    parser.add_argument("--svg", type=pathlib.Path, metavar="DIR",
                        help="also write one chart per map, DIR/harvest-<M>x<M>.svg")
    args = parser.parse_args()
    root = args.root
    if not root.is_dir():
        fail(f"{root}: no such folder")
    rows = collect(root)
    trained_removed = {(size, r["seed"]) for (size, name), runs in rows.items()
                       if name == "removed" for r in runs}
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
        fail(f"no result.json under {root} (expected ROOT/map<M>/<regime>/seed<S>/)")
    print("| map | regime | seeds | steps | final return | first 40 (% of budget) | "
          "approx_kl | invalid / episode | wall s / run |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (size, name), runs in sorted(rows.items(), key=lambda kv: (kv[0][0],
                                                                   regime_order(kv[0][1]))):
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
    if args.svg is None:
        return
    args.svg.mkdir(parents=True, exist_ok=True)
    for size in sorted({size for size, _ in rows}):
        regimes, budget, missing = {}, 1, []
        for (s, name), runs in rows.items():
            if s != size or name == "removed":  # removed trains as masking: no line of its own
                continue
            curves = []
            for r in runs:
                log = r["dir"] / "episodes.csv"
                if log.exists():
                    curves.append(rolling_curve(log, r["steps"]))
                else:
                    missing.append(str(log))
            if curves:
                regimes[name] = curves
            budget = max([budget] + [r["steps"] for r in runs])
        for log in missing:
            print(f"harvest-summary.py: {log}: missing, that run has no line in the chart",
                  file=sys.stderr)
        if regimes:
            path = args.svg / f"harvest-{size}x{size}.svg"
            path.write_text(chart(size, regimes, budget))
            print(f"\n{path}: {len(regimes)} regimes")


if __name__ == "__main__":
    main()
