"""Where the studies find the repository and the shared data (``../shared`` beside the repo)."""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # the repository
BAGS = os.path.join(ROOT, "bags")                                     # the sample bags
SHARED = os.path.join(ROOT, "..", "shared")                           # the project's shared data
