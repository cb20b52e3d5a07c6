#!/usr/bin/env python3
"""Draws our training curves beside the authors' as one SVG: success rate and policy entropy
against environment steps. The authors' curve comes from their published training log,
docs/data/authors-training-log.csv (see docs/data/README.md).

Usage:
  compare_curves.py OUT.svg LABEL=train.csv [LABEL=train.csv ...]
  compare_curves.py --authors AUTHORS.csv OUT.svg LABEL=train.csv [...]
  compare_curves.py --authors-stats [--authors AUTHORS.csv]

train.csv is what `maskrl-nav train` writes into its --out directory; where it has the periodic
evaluation (`train --eval-every`), its success is drawn too, dashed. --authors-stats prints
the figures docs/RESULTS.md quotes from the authors' log (per stage: episodes, successes,
rolling episode length, wall time; and the PPO statistics over all updates) and draws nothing.
The older form `compare_curves.py OUT.svg AUTHORS.csv LABEL=train.csv ...` still works."""
import argparse
import csv
import math
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_AUTHORS = ROOT / "docs" / "data" / "authors-training-log.csv"


def val(r, k):
    return float(r[k]) if r.get(k) not in (None, "") else math.nan


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def quantile(values, p):
    values = sorted(values)
    return values[int(p * (len(values) - 1))]


def authors_stats(rows):
    """Prints what docs/RESULTS.md quotes from the authors' log."""
    stages = {}
    for r in rows:
        stages.setdefault(int(r["stage"]), []).append(r)
    print(f"{len(rows)} PPO updates, {rows[-1]['step']} steps, {rows[-1]['episodes']} episodes, "
          f"{rows[-1]['reached']} reached")
    print("stage  steps      episodes  reached  rolling length at end  wall time (s)  "
          "learning rate of its first update")
    episodes = reached = 0
    total_time = 0.0
    for s, rs in sorted(stages.items()):
        last = rs[-1]
        # sb3's fps is the whole run's step count over the time since this stage's learn()
        # call began, so the stage's wall time is its last step over its last fps.
        seconds = int(last["step"]) / float(last["fps"])
        total_time += seconds
        first_lr = next((r["learning_rate"] for r in rs if r["learning_rate"]), "")
        print(f"{s:<6} {int(last['step']) - int(rs[0]['step']) + 2048:<10} "
              f"{int(last['episodes']) - episodes:<9} {int(last['reached']) - reached:<8} "
              f"{float(last['ep_len_mean']):<22.0f} {seconds:<14.0f} {first_lr}")
        episodes, reached = int(last["episodes"]), int(last["reached"])
    print(f"wall time {total_time:.0f} s ({total_time / 3600:.2f} h), "
          f"{int(rows[-1]['step']) / total_time:.0f} steps/s overall")
    for key, label, sign in [("entropy_loss", "policy entropy (nats)", -1),
                             ("approx_kl", "approx_kl", 1), ("clip_fraction", "clip fraction", 1),
                             ("value_loss", "value loss", 1)]:
        v = [sign * val(r, key) for r in rows if r.get(key) not in (None, "")]
        qs = ", ".join(f"{p:.0%} {quantile(v, p):.3g}" for p in (0.05, 0.25, 0.5, 0.75, 0.95))
        print(f"{label}: {len(v)} updates; quantiles {qs}; mean {statistics.mean(v):.3g}")
    clip = [val(r, "clip_fraction") for r in rows if r.get("clip_fraction") not in (None, "")]
    print(f"clip fraction exactly 0 in {sum(c == 0 for c in clip) / len(clip):.1%} of updates")
    print(f"uniform over 3, 4 or 5 allowed actions: entropy {math.log(3):.2f}, "
          f"{math.log(4):.2f}, {math.log(5):.2f} nats")


def draw(out, authors, labelled):
    series = []  # (label, colour, steps, success, entropy)
    rows = read_rows(authors)
    series.append(("authors (Webots, paper preset; cumulative success)", "#444",
                   [int(r["step"]) for r in rows], [val(r, "success_cumulative") for r in rows],
                   [-val(r, "entropy_loss") for r in rows]))
    colours = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a"]
    evaluations = []  # (colour, steps, success) of the runs with a periodic evaluation
    for i, arg in enumerate(labelled):
        label, path = arg.split("=", 1)
        rs = read_rows(path)
        colour = colours[i % len(colours)]
        series.append((label, colour, [int(r["total_steps"]) for r in rs],
                       [val(r, "success_rate") for r in rs], [val(r, "entropy") for r in rs]))
        done = [r for r in rs if not math.isnan(val(r, "eval_success_rate"))]
        if done:
            evaluations.append((colour, [int(r["total_steps"]) for r in done],
                                [val(r, "eval_success_rate") for r in done]))

    W, PH, L, R, T, G = 780, 220, 70, 20, 50, 60
    H = T + 2 * (PH + G) + 20 * len(series)
    x_max = max(max(s[2]) for s in series)
    svg = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{W}' height='{H}' "
           "font-family='sans-serif' font-size='12'><rect width='100%' height='100%' fill='white'/>",
           f"<text x='{W/2}' y='24' text-anchor='middle' font-size='15'>Training curves: ours and "
           "the authors'</text>"]
    for k, (title, idx, lo, hi) in enumerate([("success rate", 3, 0.0, 1.0),
                                              ("policy entropy (nats)", 4, 0.0, math.log(5))]):
        y0 = T + k * (PH + G)
        pw = W - L - R
        px = lambda x: L + pw * x / x_max
        py = lambda y: y0 + PH - PH * (min(max(y, lo), hi) - lo) / (hi - lo)
        svg.append(f"<rect x='{L}' y='{y0}' width='{pw}' height='{PH}' fill='none' stroke='#888'/>")
        svg.append(f"<text x='{L}' y='{y0-6}' font-size='13'>{title}</text>")
        for t in range(5):
            yv, xv = lo + (hi - lo) * t / 4, x_max * t / 4
            svg.append(f"<text x='{L-6}' y='{py(yv)+4}' text-anchor='end'>{yv:.2f}</text>")
            svg.append(f"<text x='{px(xv)}' y='{y0+PH+16}' text-anchor='middle'>{xv/1e6:.1f}M</text>")
        for label, colour, xs, *ys in series:
            pts = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in zip(xs, ys[idx - 3])
                           if not math.isnan(y))
            svg.append(f"<polyline fill='none' stroke='{colour}' stroke-width='1.5' points='{pts}'/>")
        if idx == 3:  # the periodic evaluation: dashed, a dot per evaluation
            for colour, xs, ys in evaluations:
                pts = [(px(x), py(y)) for x, y in zip(xs, ys)]
                svg.append(f"<polyline fill='none' stroke='{colour}' stroke-width='1.2' "
                           "stroke-dasharray='5,3' points='" +
                           " ".join(f"{x:.1f},{y:.1f}" for x, y in pts) + "'/>")
                svg.extend(f"<circle cx='{x:.1f}' cy='{y:.1f}' r='2.5' fill='{colour}'/>"
                           for x, y in pts)
    yl = T + 2 * (PH + G) - 20
    for i, (label, colour, *_) in enumerate(series):
        svg.append(f"<text x='{L}' y='{yl + 18*i}' fill='{colour}'>{label}</text>")
    if evaluations:
        svg.append(f"<text x='{W-R}' y='{yl + 18}' text-anchor='end'>dashed with dots: periodic "
                   "evaluation (60 maps)</text>")
    svg.append(f"<text x='{W-R}' y='{yl}' text-anchor='end'>environment steps</text></svg>")
    Path(out).write_text("\n".join(svg) + "\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    parser.add_argument("--authors", default=str(DEFAULT_AUTHORS),
                        help="the authors' training log (default: %(default)s)")
    parser.add_argument("--authors-stats", action="store_true",
                        help="print the figures quoted from the authors' log and exit")
    parser.add_argument("out", nargs="?", help="the SVG to write")
    parser.add_argument("curves", nargs="*", help="LABEL=train.csv, one per curve of ours")
    args = parser.parse_args()
    authors = args.authors
    if args.authors_stats:
        authors_stats(read_rows(authors))
        return
    curves = args.curves
    if curves and "=" not in curves[0]:  # the older form: OUT.svg AUTHORS.csv LABEL=...
        authors, curves = curves[0], curves[1:]
    if args.out is None or not curves:
        parser.error("give OUT.svg and at least one LABEL=train.csv")
    if not Path(authors).is_file():
        sys.exit(f"compare_curves.py: the authors' log {authors} is missing")
    draw(args.out, authors, curves)


if __name__ == "__main__":
    main()
