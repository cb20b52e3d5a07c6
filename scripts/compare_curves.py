#!/usr/bin/env python3
"""Draws our training curves beside the authors' (spec/authors-training-log.csv) as one SVG:
success rate and policy entropy against environment steps.
Usage: compare_curves.py OUT.svg AUTHORS.csv LABEL=train.csv [LABEL=train.csv ...]"""
import csv
import math
import sys

out, authors = sys.argv[1], sys.argv[2]
series = []  # (label, colour, steps, success, entropy)
rows = list(csv.DictReader(open(authors)))
val = lambda r, k: float(r[k]) if r.get(k) not in (None, "") else math.nan
series.append(("authors (Webots, paper preset; cumulative success)", "#444",
               [int(r["step"]) for r in rows], [val(r, "success_cumulative") for r in rows],
               [-val(r, "entropy_loss") for r in rows]))
colours = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a"]
for i, arg in enumerate(sys.argv[3:]):
    label, path = arg.split("=", 1)
    rs = list(csv.DictReader(open(path)))
    series.append((label, colours[i % len(colours)], [int(r["total_steps"]) for r in rs],
                   [val(r, "success_rate") for r in rs], [val(r, "entropy") for r in rs]))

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
yl = T + 2 * (PH + G) - 20
for i, (label, colour, *_) in enumerate(series):
    svg.append(f"<text x='{L}' y='{yl + 18*i}' fill='{colour}'>{label}</text>")
svg.append(f"<text x='{W-R}' y='{yl}' text-anchor='end'>environment steps</text></svg>")
open(out, "w").write("\n".join(svg) + "\n")
