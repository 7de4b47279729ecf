#!/usr/bin/env bash
# Per-step cost of bundle adjustment, graphopt against Ceres' two Schur solvers, on one BAL file
# (issue 16's comparison; README: "Large bundle adjustment").
#
#   scripts/street-per-step.sh FILE ITERATIONS
#
# Runs, in turn and pinned to core 1 with one thread: graphopt (`optimize FILE -i ITERATIONS`),
# then Ceres SPARSE_SCHUR and ITERATIVE_SCHUR (the bench's `ceres_bench bal FILE ITERATIONS
# --linear-solver ...`). Prints graphopt's time per LM trial (a rejected trial costs what an
# accepted one does), Ceres' minimizer time per LM step (its steps count rejected ones too), and
# the ratio to the faster Ceres. Set GRAPHOPT (default target/release/graphopt) and CERES_BENCH
# (default ~/.cache/graphopt-bench/ceres/ceres_bench, which ../shared/bench builds).
#
# A street of any size: graphopt simulate ba --layout street --cameras 1000 --points 500000 -o F
set -euo pipefail
file=${1:?usage: street-per-step.sh FILE ITERATIONS}
iters=${2:?usage: street-per-step.sh FILE ITERATIONS}
go=${GRAPHOPT:-target/release/graphopt}
ceres=${CERES_BENCH:-$HOME/.cache/graphopt-bench/ceres/ceres_bench}
[ -x "$go" ] || { echo "no graphopt binary at $go (cargo build --release)" >&2; exit 1; }
[ -x "$ceres" ] || { echo "no ceres_bench at $ceres (see ../shared/bench/README.md)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

taskset -c 1 "$go" optimize "$file" --threads 1 -q -i "$iters" --stats "$tmp/go.json"
for solver in sparse_schur iterative_schur; do
    taskset -c 1 "$ceres" bal "$file" "$iters" --linear-solver "$solver" 2>/dev/null | tail -1 \
        > "$tmp/$solver.json"
done
python3 - "$tmp" <<'PY'
import json, sys
tmp = sys.argv[1]
go = json.load(open(f"{tmp}/go.json"))
trials = sum(i["trials"] for i in go["per_iteration"])
secs = sum(i["seconds"] for i in go["per_iteration"])
ours = secs / trials
print(f"graphopt: {1e3 * ours:.1f} ms per trial ({trials} trials, {secs:.2f} s, chi2 {go['final_chi2']:.6g})")
best = None
for solver in ("sparse_schur", "iterative_schur"):
    c = json.load(open(f"{tmp}/{solver}.json"))
    per = c["seconds_minimizer"] / c["lm_steps"]
    best = per if best is None else min(best, per)
    print(f"Ceres {solver}: {1e3 * per:.1f} ms per step ({c['lm_steps']} steps, "
          f"{c['seconds_minimizer']:.2f} s, chi2 {c['final_chi2']:.6g})")
print(f"graphopt / fastest Ceres: {ours / best:.3f}")
PY
