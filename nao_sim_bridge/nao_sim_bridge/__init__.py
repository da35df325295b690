"""MuJoCo-simulated NAO H25 behind ROS 2 topics (MJCF from nao_retarget.nao_model)."""
