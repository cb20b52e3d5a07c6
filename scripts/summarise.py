#!/usr/bin/env python3
"""Summarises a reproduction directory (scripts/reproduce.sh) as Markdown tables:
Table 1 (mean +- std over training seeds per mask) and Table 2 (ablations of one agent).
Usage: summarise.py [ROOT] [EVAL]: EVAL is the evaluation folder of each run (default "eval";
"eval-777" for the second evaluation seed of MASKRL_EVAL_SEED2=777)."""
import json
import statistics
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/repro")
eval_dir = sys.argv[2] if len(sys.argv) > 2 else "eval"
if not root.is_dir():
    sys.exit(f"summarise.py: {root} is not a folder of runs (scripts/reproduce.sh writes one)")


def load(path):
    return json.loads(path.read_text())["overall"]


def own_evaluation(path):
    """Whether RUN/EVAL/eval.json evaluates RUN's own agent (an evaluation left from another
    run's agent is not tabled as this run's)."""
    agent = json.loads(path.read_text()).get("config", {}).get("agent", "")
    run = path.parent.parent
    if Path(agent).name == "agent.mrl" and Path(agent).parent.name == run.name:
        return True
    print(f"summarise.py: {path} evaluates {agent or 'no agent'}, not {run.name}/agent.mrl; "
          "left out", file=sys.stderr)
    return False


def fmt(values, scale, digits=1):
    values = [v * scale for v in values]
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{statistics.mean(values):.{digits}f} ± {statistics.stdev(values):.{digits}f}"


masks = ["none", "simple", "advanced"]
rows = {m: [p for p in sorted(root.glob(f"{m}-*/{eval_dir}/eval.json")) if own_evaluation(p)]
        for m in masks}
if not any(rows.values()) and not list(root.glob("ablation-*/eval.json")):
    sys.exit(f"summarise.py: no evaluations under {root} (MASK-SEED/{eval_dir}/eval.json)")
print("| | " + " | ".join(f"{m} mask ({len(rows[m])} seeds)" for m in masks) + " |")
print("|---|" + "---|" * len(masks))
for label, key, scale in [("success %", "success_rate", 100), ("reward (x100)", "reward_mean", 0.01),
                          ("episode length (x1000 steps)", "length_mean", 0.001),
                          ("steps in contact (x1000)", "collision_steps_mean", 0.001)]:
    cells = [fmt([load(p)[key] for p in rows[m]], scale) if rows[m] else "-" for m in masks]
    print(f"| {label} | " + " | ".join(cells) + " |")
print()
print("per seed (success %):", {m: [round(100 * load(p)["success_rate"], 1) for p in rows[m]]
                                for m in masks})
print()
abl = ["no-distance", "half", "no-touch", "mask-only", "full"]
names = ["no distance sensors", "50 % of them", "no touch sensors", "mask only", "full"]
have = [a for a in abl if (root / f"ablation-{a}" / "eval.json").exists()]
if have:
    print("| | " + " | ".join(names[abl.index(a)] for a in have) + " |")
    print("|---|" + "---|" * len(have))
    for label, key, scale in [("success %", "success_rate", 100), ("reward (x100)", "reward_mean", 0.01),
                              ("length (x1000)", "length_mean", 0.001),
                              ("steps in contact (x1000)", "collision_steps_mean", 0.001)]:
        cells = [fmt([load(root / f"ablation-{a}" / "eval.json")[key]], scale) for a in have]
        print(f"| {label} | " + " | ".join(cells) + " |")
