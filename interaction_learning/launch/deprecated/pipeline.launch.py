"""Deprecated: the launch file moved to interaction_bringup. This one warns and includes it
with the same arguments:

    ros2 launch interaction_bringup pipeline.launch.py model:=/path/to/model.npz ...
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription, LogInfo
from launch.launch_description_sources import PythonLaunchDescriptionSource


def generate_launch_description():
    moved = os.path.join(get_package_share_directory("interaction_bringup"), "launch",
                         "pipeline.launch.py")
    return LaunchDescription([
        LogInfo(msg="`ros2 launch interaction_learning pipeline.launch.py` is deprecated: use "
                    "`ros2 launch interaction_bringup pipeline.launch.py` (same arguments)"),
        IncludeLaunchDescription(PythonLaunchDescriptionSource(moved)),
    ])
