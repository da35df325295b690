"""Argument checking shared by the command-line tools: every argument is checked before any
long work starts, and a bad one is one line on stderr (``prog: error: ...``) with exit code 2,
never a traceback or a usage dump."""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile

__all__ = ["ArgumentParser", "generator_parser", "number", "output_file", "output_folder",
           "check_output_file", "StoreWithDeprecatedAlias"]


class ArgumentParser(argparse.ArgumentParser):
    """argparse.ArgumentParser whose errors are one line: ``prog: error: message``, exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def generator_parser(prog, doc, out_default, out_help) -> ArgumentParser:
    """The parser of a command that generates data from a seed: ``doc`` (the module docstring)
    as the description, ``--out`` (the folder it fills, default ``out_default``) and ``--seed``
    (default 0: the same seed gives the same output). The command adds its own arguments."""
    ap = ArgumentParser(prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=out_default, type=output_folder,
                    help=f"{out_help} (default: {out_default})")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    return ap


def number(kind=float, low=None, high=None, low_open=False, what="value"):
    """An argparse ``type``: a finite number of ``kind`` in [low, high] (low excluded when
    ``low_open``)."""
    def convert(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a {'whole ' if kind is int else ''}"
                                             f"number, got {text!r}") from None
        if kind is float and not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{what} must be finite, got {text!r}")
        if low is not None and (v <= low if low_open else v < low):
            raise argparse.ArgumentTypeError(f"{what} must be {'>' if low_open else '>='} {low:g}, "
                                             f"got {text!r}")
        if high is not None and v > high:
            raise argparse.ArgumentTypeError(f"{what} must be <= {high:g}, got {text!r}")
        return v
    return convert


def check_output_file(path) -> str | None:
    """Why a file cannot be written at ``path`` (None when it can): a folder, an unwritable
    file or folder (missing parent folders are judged by their nearest existing ancestor, where
    they would be created)."""
    path = os.path.abspath(os.fspath(path))
    if os.path.isdir(path):
        return f"{path} is a directory"
    if os.path.exists(path) and not os.access(path, os.W_OK):
        return f"{path} is not writable"
    folder = os.path.dirname(path)
    while not os.path.isdir(folder):
        if os.path.exists(folder):
            return f"{folder} is not a folder"
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    try:
        fd, probe = tempfile.mkstemp(prefix=".tmp-probe-", dir=folder)
    except OSError as exc:
        return f"cannot write in {folder}: {exc.strerror or exc}"
    os.close(fd)
    os.unlink(probe)
    return None


def output_file(text):
    """An argparse ``type`` for a file to be written (checked now, written later)."""
    problem = check_output_file(text)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return text


def output_folder(text):
    """An argparse ``type`` for a folder to be created or filled."""
    path = os.path.abspath(text)
    if os.path.exists(path) and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{path} exists and is not a folder")
    problem = check_output_file(os.path.join(path, "probe"))
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return text


class StoreWithDeprecatedAlias(argparse._StoreAction):
    """``store`` for a flag that was renamed: its first option string is the name now, the
    option strings in ``deprecated=`` (also given to ``add_argument``) still work and print a
    warning naming the new one (a name that had several meanings keeps working)."""

    def __init__(self, option_strings, dest, deprecated=(), **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.deprecated = tuple(deprecated)

    def __call__(self, parser, namespace, values, option_string=None):
        if option_string in self.deprecated:
            print(f"{parser.prog}: warning: {option_string} is deprecated, use "
                  f"{self.option_strings[0]}", file=sys.stderr)
        setattr(namespace, self.dest, values)
