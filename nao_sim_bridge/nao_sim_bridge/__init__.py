"""MuJoCo-simulated NAO H25 behind ROS 2 topics (issue 7, not built yet)."""
