#!/usr/bin/env bash
# The README's table of LM schedules: iterations, linear solves and final chi2 of every schedule
# (and Gauss-Newton) on every shared dataset and simulated world, from the file's estimate and
# from the default start (--guess auto). One thread; counts do not depend on timing.
#
#   scripts/lm-schedule-table.sh [FILE...]     (default: ../shared/datasets/* + simulated worlds)
set -u
G="${GRAPHOPT:-target/release/graphopt}"
ITERS="${ITERS:-100}"
TMP="$(mktemp -d)"; trap 'rm -rf "$TMP"' EXIT
FILES=("$@")
if [ ${#FILES[@]} -eq 0 ]; then
  D="${GRAPHOPT_DATASETS:-../shared/datasets}"
  for f in input_INTEL_g2o.g2o input_M3500_g2o.g2o sphere2500.g2o parking-garage.g2o \
           simulation-pose-landmark.g2o problem-49-7776-pre.txt; do FILES+=("$D/$f"); done
  "$G" simulate 2d --poses 1000 --seed 1 -o "$TMP/sim-2d-1000.g2o" >/dev/null
  "$G" simulate 2d --poses 10000 --seed 7 -o "$TMP/sim-2d-10000.g2o" >/dev/null
  "$G" simulate 3d --world sphere -o "$TMP/sim-3d-sphere.g2o" >/dev/null
  "$G" simulate 3d --world grid -o "$TMP/sim-3d-grid.g2o" >/dev/null
  "$G" simulate ba -o "$TMP/sim-ba.txt" >/dev/null
  FILES+=("$TMP"/sim-2d-1000.g2o "$TMP"/sim-2d-10000.g2o "$TMP"/sim-3d-sphere.g2o "$TMP"/sim-3d-grid.g2o "$TMP"/sim-ba.txt)
fi
CONFIGS="${CONFIGS:-gn nielsen ceres ceres-nonmonotonic gtsam undamped-first}"
GUESSES="${GUESSES:-none auto}"
printf 'file\tguess\tconfig\titerations\tsolves\tfinal_chi2\tstop\tseconds\n'
for f in "${FILES[@]}"; do
  for guess in $GUESSES; do
    for c in $CONFIGS; do
      if [ "$c" = gn ]; then a=(--algorithm gn); else a=(--algorithm lm --lm-schedule "$c"); fi
      "$G" optimize "$f" -i "$ITERS" --threads 1 --guess "$guess" "${a[@]}" ${EXTRA:-} \
        --stats "$TMP/s.json" --quiet 2>/dev/null || { printf '%s\t%s\t%s\tfailed\n' "$(basename "$f")" "$guess" "$c"; continue; }
      python3 - "$TMP/s.json" "$(basename "$f")" "$guess" "$c" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
solves = sum(i["trials"] for i in s["per_iteration"])
print("\t".join([sys.argv[2], sys.argv[3], sys.argv[4], str(s["iterations"]), str(solves),
                 "%.10g" % s["final_chi2"], s["stop_reason"], "%.3f" % s["seconds"]]))
PY
    done
  done
done
