#!/usr/bin/env python3
"""Prints the time-to-converge table of issue 18 from the JSON lines of ../shared/bench/compare.sh.

  scripts/converge_table.py runs.jsonl [more.jsonl ...]

Per dataset and system: LM iterations, the median over the repeats of the system's own
optimization time (`seconds_optimize`), the final chi2 re-scored by the bench's chi2_ref.py
(g2o's error for pose graphs, every observation for BAL), whether that reaches the lowest chi2
any system reached within 1e-6 relative, and the time as a ratio to the fastest peer's (the
fastest other system, whatever chi2 it ended at; the ratio to the fastest peer that reached the
best is shown too).
"""
import json
import statistics
import sys
from collections import defaultdict


def ref_final(d):
    """The re-scored final chi2: g2o's convention for pose graphs, BAL's own otherwise."""
    for key in ("ref_final_chi2_g2o", "ref_final_chi2_bal", "ref_final_chi2"):
        if d.get(key) is not None:
            return d[key]
    keys = sorted(k for k in d if k.startswith("ref_final_chi2"))
    return d[keys[0]] if keys else None


def steps(d):
    """LM steps: Ceres counts its initial evaluation as iteration 0, so use its lm_steps."""
    return d.get("lm_steps") or d.get("iterations")


def main():
    runs = defaultdict(list)
    for path in sys.argv[1:]:
        for line in open(path):
            d = json.loads(line)
            if d.get("status") not in (None, "ok") or ref_final(d) is None:
                continue
            # A system that read no edge (GTSAM on the simulator's files) converged to nothing.
            if not d.get("edges"):
                continue
            runs[(d["dataset"], d["system"])].append(d)
    datasets = sorted({k[0] for k in runs})
    print("| dataset | system | iterations | time to converge (s, median) | final chi2 (chi2_ref.py) "
          "| reached best within 1e-6 | × fastest peer | × fastest peer reaching best |")
    print("|---|---|---|---|---|---|---|---|")
    for ds in datasets:
        rows = []
        for (dd, system), rs in runs.items():
            if dd != ds:
                continue
            t = statistics.median(r["seconds_optimize"] for r in rs)
            chi2 = min(ref_final(r) for r in rs)
            rows.append((t, system, statistics.median(steps(r) for r in rs), chi2, len(rs)))
        best = min(r[3] for r in rows)
        reached = {r[1]: r[3] <= best * (1 + 1e-6) for r in rows}
        peers = [r for r in rows if r[1] != "graphopt"]
        fastest = min(peers)[0] if peers else float("nan")
        good = [r for r in peers if reached[r[1]]]
        fastest_good = min(good)[0] if good else float("nan")
        for t, system, it, chi2, n in sorted(rows):
            gap = "yes" if reached[system] else f"no ({(chi2 - best) / best:.1e})"
            print(f"| {ds} | {system} (n={n}) | {it:g} | {t:.3f} | {chi2:.10g} | {gap} "
                  f"| {t / fastest:.2f} | {t / fastest_good:.2f} |")


if __name__ == "__main__":
    main()
