#!/usr/bin/env python3
"""ctest harvest/summary: scripts/harvest-summary.py on a copy of stored runs
(docs/data/harvest-conv, 4x4 masking and penalty -0.1, seeds 1 and 2): the rows it prints
against figures computed here from the same files, the charts, and each kind of damaged
input refused with a message naming the file.
Usage: summary.py <maskrl source dir>"""
import json
import pathlib
import shutil
import statistics
import subprocess
import sys
import tempfile

source = pathlib.Path(sys.argv[1])
script = source / "scripts" / "harvest-summary.py"
stored = source / "docs" / "data" / "harvest-conv" / "map4"
failures = []


def check(condition, what):
    if not condition:
        failures.append(what)


def run(*args):
    return subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True,
                          text=True)


def fresh(scratch, name):
    """A copy of the four runs under scratch/name."""
    root = scratch / name
    for regime in ("masking", "penalty-0.1"):
        for seed in (1, 2):
            shutil.copytree(stored / regime / f"seed{seed}", root / "map4" / regime / f"seed{seed}")
    return root


def refused(root, needle, *extra):
    r = run(root, *extra)
    check(r.returncode != 0 and needle in r.stderr,
          f"{root.name}: expected a refusal containing {needle!r}, got rc {r.returncode}, "
          f"stderr {r.stderr.strip()!r}")


with tempfile.TemporaryDirectory() as tmp:
    scratch = pathlib.Path(tmp)
    root = fresh(scratch, "good")
    r = run(root, "--svg", scratch / "svg")
    check(r.returncode == 0, f"good runs: rc {r.returncode}, {r.stderr.strip()}")
    rows = {line.split("|")[2].strip(): [c.strip() for c in line.strip("|").split("|")]
            for line in r.stdout.splitlines() if line.startswith("| 4x4")}
    check(list(rows) == ["masking", "penalty -0.1", "removed"],
          f"rows in the order masking, penalty, removed: {list(rows)}")
    # the figures, from the same files
    for folder, row in (("masking", "masking"), ("penalty-0.1", "penalty -0.1")):
        results = [json.loads((root / "map4" / folder / f"seed{s}" / "result.json").read_text())
                   for s in (1, 2)]
        finals = [x["final_return"] for x in results]
        want = f"{statistics.mean(finals):.1f} ± {statistics.stdev(finals):.1f}"
        check(rows.get(row, [""] * 5)[4] == want,
              f"{row}: final return {rows.get(row)} against {want}")
    unmasked = [json.loads((root / "map4/masking" / f"seed{s}" / "result.json").read_text())
                ["evaluation_without_mask"]["mean_return"] for s in (1, 2)]
    want = f"{statistics.mean(unmasked):.1f} ± {statistics.stdev(unmasked):.1f}"
    check(rows.get("removed", [""] * 5)[4] == want,
          f"removed: the masking runs' unmasked evaluation {rows.get('removed')} against {want}")
    svg = (scratch / "svg" / "harvest-4x4.svg").read_text() if \
        (scratch / "svg" / "harvest-4x4.svg").exists() else ""
    check(svg.count("<polyline") == 2 and "removed" not in svg,
          "the chart: one line each for masking and penalty -0.1, none for removed")
    check("stroke='#08519c'" in svg, "masking keeps its colour")

    # damaged or mixed input, each refused naming the file
    bad = fresh(scratch, "stray")
    shutil.copytree(bad / "map4/masking", bad / "map4/masking.old")
    refused(bad, "masking.old/seed1/result.json: a run of map 4, masking, seed 1 in the folder")
    bad = fresh(scratch, "nan")
    p = bad / "map4/masking/seed2/result.json"
    r_ = json.loads(p.read_text())
    p.write_text(json.dumps(r_).replace(f'"approx_kl": {json.dumps(r_["approx_kl"])}',
                                        '"approx_kl": NaN'))
    refused(bad, "seed2/result.json: field 'approx_kl' = NaN: expected a finite number")
    bad = fresh(scratch, "null")
    p = bad / "map4/masking/seed2/result.json"
    r_ = json.loads(p.read_text())
    r_["final_return"] = None
    p.write_text(json.dumps(r_))
    refused(bad, "field 'final_return' = null")
    bad = fresh(scratch, "penalty-text")
    p = bad / "map4/penalty-0.1/seed1/result.json"
    r_ = json.loads(p.read_text())
    r_["penalty"] = "-0.1"
    p.write_text(json.dumps(r_))
    refused(bad, "field 'penalty' = \"-0.1\"")
    bad = fresh(scratch, "settings")
    p = bad / "map4/masking/seed2/result.json"
    r_ = json.loads(p.read_text())
    r_["policy_head_gain"] = 1.0
    p.write_text(json.dumps(r_))
    refused(bad, "seed2/result.json: trained with other settings than")
    bad = fresh(scratch, "truncated")
    p = bad / "map4/masking/seed1/result.json"
    p.write_text(p.read_text()[:200])
    refused(bad, "seed1/result.json: not a readable JSON result")
    bad = fresh(scratch, "log-cut-mid-line")
    p = bad / "map4/masking/seed1/episodes.csv"
    lines = p.read_text().splitlines()
    p.write_text("\n".join(lines[:1000]) + "\n" + lines[1000].split(",")[0])  # a row's first field
    refused(bad, "seed1/episodes.csv, line", "--svg", scratch / "svg-bad")
    bad = fresh(scratch, "log-cut-at-a-row")
    p = bad / "map4/masking/seed1/episodes.csv"
    p.write_text("\n".join(p.read_text().splitlines()[:1000]) + "\n")
    refused(bad, "seed1/episodes.csv: the last episode ends at step", "--svg", scratch / "svg-bad")
    bad = fresh(scratch, "log-nan")
    p = bad / "map4/masking/seed1/episodes.csv"
    lines = p.read_text().splitlines()
    end, _, invalid = lines[500].split(",")
    lines[500] = f"{end},nan,{invalid}"
    p.write_text("\n".join(lines) + "\n")
    refused(bad, "seed1/episodes.csv, line 501: return nan is not finite", "--svg",
            scratch / "svg-bad")
    refused(scratch / "no-such-folder", "no-such-folder: no such folder")
    (scratch / "empty").mkdir()
    refused(scratch / "empty", "no result.json under")

for f in failures:
    print("FAILED:", f)
print(f"harvest/summary: {len(failures)} failure(s)")
sys.exit(1 if failures else 0)
