#!/usr/bin/env bash
# The main job: set up, then run the furthest working stage of the pipeline.
# Today: train PPCA-IM and PM-IM libraries on synthetic interactions, evaluate them on held-out
# trials, and print the per-frame latency table (paper Fig. 6). Output goes to out/.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
cd "$ROOT"
mkdir -p out
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
"$ROOT/install/interaction_learning/lib/interaction_learning/synthetic_demo" --out out/models
"$ROOT/install/interaction_learning/lib/interaction_learning/benchmark" --quick --json out/benchmark.json
echo "main: models in out/models, latency figures in out/benchmark.json"
