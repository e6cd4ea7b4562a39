#!/usr/bin/env bash
# Regenerates the README's pictures with the server itself: `make docs-images`.
# Usage: docs/make_images.sh path/to/smcsim
set -euo pipefail
binary=$(realpath "${1:?usage: make_images.sh path/to/smcsim}")
cd "$(dirname "$0")"
work=$(mktemp -d)
trap 'kill "$pid" 2>/dev/null || true; rm -rf "$work"' EXIT
trap 'exit 1' INT TERM  # so that the EXIT trap stops the server when the script is stopped
"$binary" --host 127.0.0.1 --port 0 --db "$work/docs.db" > "$work/out.txt" 2> "$work/log.txt" &
pid=$!
for _ in $(seq 100); do grep -q listening "$work/out.txt" && break; sleep 0.1; done
base=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$work/out.txt")

post() {
  curl -sf -o /dev/null -w '%header{location}' -X POST "$base/v1/jobs" \
    -H 'Content-Type: application/json' -d "$1"
}
wait_done() {
  until curl -sf "$base$1" | grep -Eq '"status":"(succeeded|failed|canceled)"'; do sleep 0.1; done
}

ideal=$(post '{"name": "paper: unit vector, tau0 = 50"}')
layer=$(post '{"name": "boundary layer 0.1", "controller": {"boundary_layer": 0.1}}')
twist=$(post '{"name": "super-twisting", "controller": {"type": "super_twisting"}}')
for job in "$ideal" "$layer" "$twist"; do wait_done "$job"; done

curl -sf "$base$ideal/plots/dashboard.svg" -o paper-dashboard.svg
curl -sf "$base$layer/plots/dashboard.svg" -o boundary-layer-dashboard.svg
curl -sf "$base$ideal/plots/animation.svg" -o paper-animation.svg
ids="${ideal##*/},${layer##*/},${twist##*/}"
curl -sf "$base/v1/plots/compare.svg?kind=torques&jobs=$ids" -o compare-torques.svg
curl -sf "$base/v1/plots/compare.svg?kind=sliding&jobs=$ids" -o compare-sliding.svg
# The README's sweeps: the log grid and the search over tau0, and a grid over control laws
# (a categorical axis).
post_sweep() {
  curl -sf -o /dev/null -w '%header{location}' -X POST "$base/v1/sweeps" \
    -H 'Content-Type: application/json' -d "$1"
}
grid=$(post_sweep '{"name": "tau0 grid", "mode": "grid",
  "vary": {"/controller/tau0": {"from": 5, "to": 500, "steps": 41, "scale": "log"}}}')
search=$(post_sweep '{"name": "tau0 needed", "mode": "search", "param": "/controller/tau0",
  "range": [5, 200], "metric": "rms_ee_error", "target": 0.005}')
laws=$(post_sweep '{"name": "control laws", "mode": "grid",
  "vary": {"/controller": [{"type": "unit_vector"}, {"type": "unit_vector", "boundary_layer": 0.1},
                           {"type": "componentwise"}, {"type": "super_twisting"},
                           {"type": "computed_torque"}]}}')
for sweep in "$grid" "$search" "$laws"; do wait_done "$sweep"; done
curl -sf "$base$grid/plots/rms_ee_error.svg?scale=log" -o sweep_tau0_grid.svg
curl -sf "$base$search/plots/rms_ee_error.svg" -o sweep_tau0_search.svg
curl -sf "$base$laws/plots/rms_ee_error.svg?scale=log" -o sweep_controllers.svg
# The README's design study (a few seconds of simulation).
study=$(curl -sf -o /dev/null -w '%header{location}' -X POST "$base/v1/sweeps" \
  -H 'Content-Type: application/json' -d @study-example.json)
wait_done "$study"
curl -sf "$base$study/plots/pareto.svg?color=/controller/boundary_layer" -o study-pareto.svg
curl -sf "$base$study/plots/convergence.svg" -o study-convergence.svg
curl -sf "$base$study/plots/designs.svg" -o study-designs.svg
curl -sf "$base$study" > "$work/study.json"
echo "study: $(grep -o '"evaluations":[0-9]*,"feasible":[0-9]*' "$work/study.json" | head -1)"
echo "docs images written to $(pwd)"
