#!/usr/bin/env python3
"""Prints one markdown table from the JSON lines of ../shared/bench/compare.sh.

  scripts/bench_table.py runs.jsonl

Per dataset and system: vertices, edges, iterations, final chi2 (re-scored by the bench's
chi2_ref.py: g2o's error for g2o files, all observations for BAL), median seconds per iteration
over the repeats, and that time as a ratio to graphopt's measured in the same run.
"""
import json
import statistics
import sys
from collections import defaultdict


def steps(r):
    """LM steps taken: Ceres counts its initial evaluation as iteration 0, so use its lm_steps."""
    return r.get("lm_steps") or r["iterations"]


def main():
    runs = defaultdict(list)
    order = []
    for line in open(sys.argv[1]):
        d = json.loads(line)
        if d.get("status") not in (None, "ok") or not d.get("iterations"):
            continue
        key = (d["dataset"], d["system"])
        if key not in runs:
            order.append(key)
        runs[key].append(d)
    per_it = {}
    for key, rs in runs.items():
        per_it[key] = statistics.median(r["seconds_optimize"] / steps(r) for r in rs)
    print("| dataset | vertices | edges | system | iterations | final chi2 | ms / iteration | × graphopt |")
    print("|---|---|---|---|---|---|---|---|")
    for ds, system in order:
        rs = runs[(ds, system)]
        r = rs[0]
        chi2 = r.get("ref_final_chi2_g2o", r.get("ref_final_chi2_bal", r.get("final_chi2")))
        base = per_it.get((ds, "graphopt"))
        ratio = per_it[(ds, system)] / base if base else float("nan")
        print(
            f"| {ds} | {r.get('vertices', '')} | {r.get('edges', '')} | {system} | {steps(r)} | "
            f"{chi2:.6g} | {1000 * per_it[(ds, system)]:.2f} | {ratio:.2f} |"
        )


if __name__ == "__main__":
    main()
