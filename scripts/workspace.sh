# Sourced by main.sh and test.sh: set up the workspace (venv, wheels, colcon build; seconds when
# done), enter its environment at the workspace root, and keep DDS traffic on this machine.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
cd "$ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
