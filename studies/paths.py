"""Where the studies find the repository and the shared data (``../shared`` beside the repo)."""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # the repository
BAGS = os.path.join(ROOT, "bags")                                     # the sample bags
SHARED = os.path.join(ROOT, "..", "shared")                           # the project's shared data


def print_report(text, markdown=None) -> None:
    """Print a study's tables and, with ``markdown`` (a path), write them there too."""
    print("\n" + text)
    if markdown:
        with open(markdown, "w") as f:
            f.write(text + "\n")
