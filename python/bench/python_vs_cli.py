#!/usr/bin/env python3
"""Same-run timing: graphopt from Python against the graphopt CLI and GTSAM's Python LM.

    taskset -c 1 python python/bench/python_vs_cli.py [--cli target/release/graphopt]
        [--iters 20] [--reps 3] [--gtsam ../shared/bench/py/run_gtsam.py] [FILE...]

Default files: sphere2500 and Ladybug (problem-49-7776-pre.txt) from $GRAPHOPT_DATASETS or
../shared/datasets. At most `--iters` LM iterations each, stopping by each tool's own relative
tolerance unless `--rel-tol` sets one for all (`--rel-tol 0`: every iteration runs).
CLI and Python must agree bit for bit (asserted). Reported per file (medians over --reps,
interleaved): optimization seconds (graphopt's summary / stats `seconds`; GTSAM's
`seconds_optimize`), and end to end (Python: read + optimize + write in-process; CLI: the
whole process, start-up included), with the ratios the README quotes.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import tempfile
import time

import graphopt

REPO = pathlib.Path(__file__).resolve().parents[2]


def main():
    data = pathlib.Path(os.environ.get("GRAPHOPT_DATASETS", REPO.parent / "shared" / "datasets"))
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*", default=[str(data / "sphere2500.g2o"),
                                                  str(data / "problem-49-7776-pre.txt")])
    ap.add_argument("--cli", default=str(REPO / "target" / "release" / "graphopt"))
    ap.add_argument("--gtsam", default=str(REPO.parent / "shared" / "bench" / "py" / "run_gtsam.py"))
    ap.add_argument("--gtsam-python", default="python3", help="a Python with gtsam installed")
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--rel-tol", type=float, default=None,
                    help="relative tolerance for all three (default: each tool's own: graphopt 1e-10, "
                         "run_gtsam.py 1e-9); 0 runs every iteration")
    ap.add_argument("--reps", type=int, default=3)
    a = ap.parse_args()
    tmp = pathlib.Path(tempfile.mkdtemp())
    rows = []
    for f in a.files:
        py_opt, py_all, cli_opt, cli_all = [], [], [], []
        for _ in range(a.reps):
            stats = tmp / "stats.json"
            t = time.perf_counter()
            tol = [] if a.rel_tol is None else ["--rel-tol", str(a.rel_tol)]
            subprocess.run([a.cli, "optimize", f, "-q", "-i", str(a.iters), *tol,
                            "-o", str(tmp / "cli.out"), "--stats", str(stats)], check=True)
            cli_all.append(time.perf_counter() - t)
            s_cli = json.loads(stats.read_text())
            cli_opt.append(s_cli["seconds"])
            t = time.perf_counter()
            p = graphopt.read(f)
            ours = {} if a.rel_tol is None else {"relative_tolerance": a.rel_tol}
            s = p.optimize(max_iterations=a.iters, **ours)
            p.write(tmp / "py.out")
            py_all.append(time.perf_counter() - t)
            py_opt.append(s.seconds)
            assert s.final_chi2 == s_cli["final_chi2"], (s.final_chi2, s_cli["final_chi2"])
            assert (tmp / "py.out").read_bytes() == (tmp / "cli.out").read_bytes()
        g = subprocess.run([a.gtsam_python, a.gtsam, f, "--iters", str(a.iters), *tol],
                           check=True, capture_output=True, text=True)
        gt = json.loads(g.stdout.strip().splitlines()[-1])
        row = dict(
            file=pathlib.Path(f).name, iters=a.iters, iterations=s.iterations, threads=os.sched_getaffinity(0).__len__(),
            final_chi2=s.final_chi2, gtsam_final_chi2=gt.get("final_chi2"), gtsam_iterations=gt.get("iterations"),
            python_optimize_s=statistics.median(py_opt), cli_optimize_s=statistics.median(cli_opt),
            python_end_to_end_s=statistics.median(py_all), cli_end_to_end_s=statistics.median(cli_all),
            gtsam_optimize_s=gt["seconds_optimize"],
        )
        row["python_over_cli_optimize"] = row["python_optimize_s"] / row["cli_optimize_s"]
        row["python_over_cli_end_to_end"] = row["python_end_to_end_s"] / row["cli_end_to_end_s"]
        row["gtsam_over_python_optimize"] = row["gtsam_optimize_s"] / row["python_optimize_s"]
        rows.append(row)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
