#!/usr/bin/env python3
"""graphopt --gnc against GTSAM's GncLMOptimizer on simulated worlds with false loop closures.

  scripts/gnc-compare.py [--world 2d|sphere|grid] [--poses 3000] [--seeds 1,2,3]
                         [--fractions 0.05,0.2,0.5,1.0] [--loss tls] [--no-gtsam] [--dir DIR]

For each seed and fraction: `graphopt simulate` writes the world (odometry start) and its ground
truth with the false edges (`# FALSE_EDGE i j`), and the same world without false closures (same
seed: the genuine part is identical), without FIX lines (GTSAM's reader stops at them). The outlier-free world is optimized by plain LM: its RMS
position error is the reference. Then, each pinned to core 1 (`taskset -c 1`, one thread):
`graphopt optimize --gnc LOSS` and `../shared/bench/py/run_gtsam_gnc.py --loss LOSS` (odometry as
known inliers in both). Reported per system: RMS ratio to the reference, precision and recall of
the rejected edges against the recorded false ones, and the optimization time (graphopt: stats
`seconds`; GTSAM: `seconds_optimize`, GncOptimizer.optimize alone). Prints a markdown table.
Run from the project root after `cargo build --release`.
"""
import argparse
import json
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GRAPHOPT = os.environ.get("GRAPHOPT", os.path.join(ROOT, "target", "release", "graphopt"))
GTSAM_GNC = os.path.join(ROOT, "..", "shared", "bench", "py", "run_gtsam_gnc.py")
PIN = ["taskset", "-c", "1"]


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def positions(path):
    """File id -> position of every VERTEX_SE2 / VERTEX_SE3:QUAT line."""
    out = {}
    with open(path) as f:
        for line in f:
            t = line.split()
            if not t:
                continue
            if t[0] == "VERTEX_SE2":
                out[int(t[1])] = (float(t[2]), float(t[3]), 0.0)
            elif t[0] == "VERTEX_SE3:QUAT":
                out[int(t[1])] = (float(t[2]), float(t[3]), float(t[4]))
    return out


def rms(est_path, truth):
    # Both systems hold the first pose at its true value (graphopt: FIX, GTSAM: a tight prior
    # at the initial estimate, which the simulator sets to the truth), so no alignment is needed.
    est = positions(est_path)
    s = sum(sum((a - b) ** 2 for a, b in zip(est[k], truth[k])) for k in truth)
    return math.sqrt(s / len(truth))


def false_edges(path):
    out = set()
    with open(path) as f:
        for line in f:
            t = line.split()
            if len(t) == 4 and t[0] == "#" and t[1] == "FALSE_EDGE":
                out.add(tuple(sorted((int(t[2]), int(t[3])))))
    return out


def precision_recall(rejected, truth):
    rejected = {tuple(sorted(p)) for p in rejected}
    hits = len(rejected & truth)
    precision = hits / len(rejected) if rejected else 1.0
    recall = hits / len(truth) if truth else 1.0
    return precision, recall


def simulate(world, poses, seed, fraction, out, truth):
    if world == "2d":
        args = ["simulate", "2d", "--poses", str(poses)]
    elif world == "sphere":
        rings = max(2, round(math.sqrt(poses)))
        args = ["simulate", "3d", "--world", "sphere", "--rings", str(rings)]
    else:
        size = max(2, round(poses ** (1 / 3)))
        args = ["simulate", "3d", "--world", "grid", "--size", str(size)]
    run([GRAPHOPT] + args + ["--seed", str(seed), "--outliers", str(fraction), "-o", out,
                             "--ground-truth", truth])
    # GTSAM's readG2o stops reading at a FIX line (and then sees no edges): leave it out. Both
    # systems then hold the pose with the smallest id (graphopt's gauge rule, the GTSAM runner's
    # prior), so both read the same file.
    with open(out) as f:
        lines = [l for l in f if not l.startswith("FIX")]
    with open(out, "w") as f:
        f.writelines(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", default="2d", choices=["2d", "sphere", "grid"])
    ap.add_argument("--poses", type=int, default=3000)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--fractions", default="0.05,0.2,0.5,1.0")
    ap.add_argument("--loss", default="tls", choices=["tls", "gm"])
    ap.add_argument("--no-gtsam", action="store_true")
    ap.add_argument("--dir", default="/tmp/graphopt-gnc-compare")
    a = ap.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    rows = []
    for seed in [int(s) for s in a.seeds.split(",")]:
        clean, clean_truth = (os.path.join(a.dir, f"clean-{seed}{x}.g2o") for x in ("", "-truth"))
        simulate(a.world, a.poses, seed, 0.0, clean, clean_truth)
        truth = positions(clean_truth)
        clean_opt = os.path.join(a.dir, f"clean-{seed}-opt.g2o")
        run([GRAPHOPT, "optimize", clean, "-o", clean_opt, "--quiet"])
        ref = rms(clean_opt, truth)
        for fraction in [float(f) for f in a.fractions.split(",")]:
            name = f"{a.world}-{seed}-{fraction}"
            world, wtruth = (os.path.join(a.dir, f"{name}{x}.g2o") for x in ("", "-truth"))
            simulate(a.world, a.poses, seed, fraction, world, wtruth)
            bad = false_edges(wtruth)
            out, stats = os.path.join(a.dir, f"{name}-gnc.g2o"), os.path.join(a.dir, f"{name}.json")
            run(PIN + [GRAPHOPT, "optimize", world, "--gnc", a.loss, "--threads", "1", "-o", out,
                       "--stats", stats, "--quiet"])
            st = json.load(open(stats))
            p, r = precision_recall(st["rejected_edge_ids"], bad)
            row = {"world": a.world, "seed": seed, "fraction": fraction, "false": len(bad),
                   "edges": st["edges"], "ref_rms": ref,
                   "graphopt": {"ratio": rms(out, truth) / ref, "precision": p, "recall": r,
                                "seconds": st["seconds"], "stages": st["gnc"]["stages"],
                                "iterations": st["iterations"]}}
            if not a.no_gtsam:
                est = os.path.join(a.dir, f"{name}-gtsam.g2o")
                g = json.loads(run(PIN + [sys.executable, GTSAM_GNC, world, "--loss", a.loss,
                                          "--save-estimate", est]))
                p, r = precision_recall(g["rejected_pairs"], bad)
                row["gtsam"] = {"ratio": rms(est, truth) / ref, "precision": p, "recall": r,
                                "seconds": g["seconds_optimize"]}
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    print(f"| world | seed | false closures | graphopt RMS ratio | P / R | time (s) | GTSAM RMS ratio | P / R | time (s) | GTSAM / graphopt time |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        go = row["graphopt"]
        cells = [row["world"], str(row["seed"]),
                 f"{row['fraction']:g} ({row['false']})",
                 f"{go['ratio']:.3f}", f"{go['precision']:.3f} / {go['recall']:.3f}",
                 f"{go['seconds']:.3f}"]
        if "gtsam" in row:
            gt = row["gtsam"]
            cells += [f"{gt['ratio']:.3f}", f"{gt['precision']:.3f} / {gt['recall']:.3f}",
                      f"{gt['seconds']:.2f}", f"{gt['seconds'] / go['seconds']:.0f}x"]
        else:
            cells += ["", "", "", ""]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
