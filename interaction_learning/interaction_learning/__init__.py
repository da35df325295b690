"""Learning responsive robot behaviour by imitation: PPCA-IM and PM-IM interaction models.

The modules here import no rclpy (the ROS nodes live in ``interaction_learning.nodes``), so the
maths can be tested and benchmarked alone.
"""
from .library import InteractionLibrary, OnlinePredictor, select_n_states
from .model_io import ModelFileError, load_library, save_library
from .models.pm_im import ForwardFilter, PathMapHMM
from .models.ppca_im import PPCA, EmbeddingWindow, PPCAInteractionModel, TemporalEmbedding

__all__ = ["InteractionLibrary", "OnlinePredictor", "select_n_states", "ModelFileError",
           "load_library", "save_library", "ForwardFilter", "PathMapHMM", "PPCA",
           "EmbeddingWindow", "PPCAInteractionModel", "TemporalEmbedding"]
