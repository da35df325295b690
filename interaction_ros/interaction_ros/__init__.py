"""The shared ROS layer of the interaction packages (interaction_learning, nao_retarget,
nao_sim_bridge, interaction_bringup build on it; it depends on none of them).

* :mod:`~interaction_ros.blas_threads` — pins the math libraries' threads; every node and tool
  imports it first, before numpy.
* :mod:`~interaction_ros.node` — ``LeanNode``, ``declare`` and the parameter helpers,
  ``run_node`` (the `ros2 run` entry of every node).
* :mod:`~interaction_ros.topics` — the relative topic names, bag names, QoS kinds.
* :mod:`~interaction_ros.stamps` — integer-nanosecond stamps and durations.
* :mod:`~interaction_ros.heap` — freezing a process's start-up heap out of the collector.

Importing the package loads nothing else (no rclpy, no numpy).
"""
