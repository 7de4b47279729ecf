#!/usr/bin/env bash
# One table: graphopt against g2o, Ceres and GTSAM on every shared dataset, same machine, same run,
# single-threaded and pinned to one core (see ../shared/bench/README.md for the one-time set-up).
#
#   scripts/bench-table.sh [ITERS] [REPEAT]      (defaults 20 and 3)
set -euo pipefail
cd "$(dirname "$0")/.."
ITERS="${1:-20}"
REPEAT="${2:-3}"
DATA="${GRAPHOPT_DATASETS:-../shared/datasets}"
export CERES_BENCH="${CERES_BENCH:-$HOME/.cache/graphopt-bench/ceres/ceres_bench}"
cargo build --release --quiet
OUT="$(mktemp)"
taskset -c 1 ../shared/bench/compare.sh --systems graphopt,g2o,ceres,gtsam --repeat "$REPEAT" --iters "$ITERS" \
  "$DATA"/input_INTEL_g2o.g2o "$DATA"/input_M3500_g2o.g2o "$DATA"/simulation-pose-landmark.g2o \
  "$DATA"/sphere2500.g2o "$DATA"/parking-garage.g2o "$DATA"/problem-49-7776-pre.txt > "$OUT"
echo "measured $(date -u +%Y-%m-%d) on $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
python3 scripts/bench_table.py "$OUT"
rm -f "$OUT"
