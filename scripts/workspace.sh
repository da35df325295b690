# Sourced by main.sh and test.sh: set up the workspace (venv, wheels, colcon build; seconds when
# done), enter its environment at the workspace root, and keep DDS traffic on this machine.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
cd "$ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# The standard ros2 tools (ros2cli, ros2 launch, tf2_msgs, naoqi_bridge_msgs), when installed
# (.ci/run builds them from ../shared/ros2_tools into build/ros2_tools): ROS2_TOOLS_SETUP, else
# that default place. The tests and the main job's parts that use them skip without them.
ROS2_TOOLS_SETUP="${ROS2_TOOLS_SETUP:-$ROOT/build/ros2_tools/install/setup.bash}"
if [ -f "$ROS2_TOOLS_SETUP" ]; then
  set +u
  # shellcheck disable=SC1090
  source "$ROS2_TOOLS_SETUP"
  set -u
fi
