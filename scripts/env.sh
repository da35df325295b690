# Source this file (bash) to use the workspace: `source scripts/env.sh`.
# It activates .venv (ROS 2 Jazzy from PyPI) and overlays install/ (our packages, `ros2 run` layout).
_ws_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_ws_venv="$_ws_root/.venv"
if [ ! -f "$_ws_root/install/setup.bash" ]; then
  echo "workspace not built: run $_ws_root/scripts/setup.sh" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_ws_venv/bin/activate"
export AMENT_PREFIX_PATH="$_ws_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$_ws_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
# colcon's setup.bash reads unset variables: tolerate a caller's `set -u` while sourcing it.
case $- in *u*) _ws_nounset=1; set +u;; *) _ws_nounset=;; esac
# The venv holds no local_setup.* files, which colcon's setup.bash warns about: silence only that.
source "$_ws_root/install/setup.bash" 2> >(grep -v "local_setup" >&2)
[ -n "$_ws_nounset" ] && set -u
# What ros_wheels_bootstrapper would do by re-executing every Python process at import of rclpy:
# put the venv's lib/ and the wheels' bundled ros_*.libs on LD_LIBRARY_PATH once, here.
_ws_site="$("$_ws_venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
_ws_libs="$_ws_venv/lib"
for _d in "$_ws_site"/ros_*.libs; do [ -d "$_d" ] && _ws_libs="$_ws_libs:$_d"; done
export LD_LIBRARY_PATH="$_ws_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Every participant re-announces itself every 0.5 s (not Fast DDS's 3 s), so a process that starts
# late (a respawned node, a tool) finds the others within about a second; a profile file you set
# yourself wins (doc/real_nao.md, "Faults").
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_ws_root/install/interaction_bringup/share/interaction_bringup/config/fastdds_discovery.xml}"
unset _ws_root _ws_venv _ws_site _ws_libs _d _ws_nounset
# MuJoCo renders offscreen through EGL on a headless machine.
if [ -z "${DISPLAY:-}" ]; then export MUJOCO_GL="${MUJOCO_GL:-egl}"; fi
