"""Files a node creates. No rclpy."""
from __future__ import annotations

import os

__all__ = ["create_new_file"]


def create_new_file(path):
    """Open a new file for writing (binary) that did not exist: never overwrites a file and never
    follows a symbolic link at ``path`` (FileExistsError when anything is there)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    return os.fdopen(os.open(os.fspath(path), flags, 0o644), "wb")
