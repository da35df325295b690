#!/usr/bin/env bash
# The main job: set up (venv, wheels, colcon build; seconds when done), then the whole story of
# the paper: train PPCA-IM and PM-IM from the sample bags, replay held-out interactions through
# the node graph (ingest -> inference -> retarget -> simulated NAO) as separate processes,
# record it, and write a report with figures. Extra arguments go to scripts/main_job.py
# (e.g. --quick, --out DIR).
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/workspace.sh"
exec python "$ROOT/scripts/main_job.py" "$@"
