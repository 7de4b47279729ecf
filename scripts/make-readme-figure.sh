#!/bin/sh
# Regenerates docs/map.svg, the picture in the README: the built-in simulated 2D world
# (1000 poses, seed 42), before and after optimization, drawn by graphopt itself.
# Usage: scripts/make-readme-figure.sh   (from anywhere; builds the release binary first)
set -eu
cd "$(dirname "$0")/.."
cargo build --release --bin graphopt
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
./target/release/graphopt simulate 2d --seed 42 -o "$tmp/world.g2o"
./target/release/graphopt optimize "$tmp/world.g2o" -q -o "$tmp/optimized.g2o" \
    --stats "$tmp/stats.json" --plot docs/map.svg
./target/release/graphopt plot --stats "$tmp/stats.json" -o docs/chi2.svg
echo "wrote docs/map.svg and docs/chi2.svg"
