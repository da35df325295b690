"""Learning responsive robot behaviour by imitation: interaction models (PPCA-IM, PM-IM and
whatever else ``interaction_learning.models`` registers), libraries, model files.

The modules here import no rclpy (the ROS nodes live in ``interaction_learning.nodes``), so the
maths can be tested and benchmarked alone.
"""
from .library import InteractionLibrary, OnlinePredictor
from .model_io import ModelFileError, load_library, save_library
from .models import algorithm_names, get_algorithm

__all__ = ["InteractionLibrary", "OnlinePredictor", "ModelFileError", "load_library",
           "save_library", "algorithm_names", "get_algorithm"]
