"""The launch file moved to interaction_bringup (which depends on this package, so this one
cannot start it): loading this name fails with one line naming the new one.

    ros2 launch interaction_bringup pipeline.launch.py model:=/path/to/model.npz ...
"""


def generate_launch_description():
    raise RuntimeError("moved: `ros2 launch interaction_learning pipeline.launch.py` is now "
                       "`ros2 launch interaction_bringup pipeline.launch.py` (same arguments)")
