"""BVH (BioVision Hierarchy) reading, writing and forward kinematics.

Handles any valid file: a hierarchy of joints with offsets, any rotation channel order per joint,
position channels on the root or on any joint, End Sites, any frame time (CMU conversions at
120 Hz, Kinect tools at 30 Hz). Angles in a BVH file are in degrees; channels are applied in the
order they are listed (``Zrotation Yrotation Xrotation`` means R = Rz Ry Rx, intrinsic), after the
joint's offset and position channels. A malformed file raises :class:`BVHError` naming the file
and the line.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

__all__ = ["BVHError", "BVHJoint", "BVH", "read_bvh", "write_bvh", "axis_rotations"]

# Plausible frame times [s]: capture systems run at 0.1 Hz .. 10 kHz (1e-300 or inf is a broken
# file, not a recording).
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 10.0
_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}


class BVHError(ValueError):
    """A malformed BVH file; the message names the file and the line."""


@dataclass
class BVHJoint:
    name: str
    parent: int                      # index into BVH.joints, -1 for the root
    offset: np.ndarray               # (3,) in the file's length unit
    channels: list = field(default_factory=list)
    end_site: np.ndarray | None = None   # offset of the End Site, if any
    channel_start: int = 0           # first column of this joint in the motion matrix


@dataclass
class BVH:
    joints: list                     # list[BVHJoint], parents before children
    frame_time: float                # seconds per frame
    motion: np.ndarray               # (frames, channels), as in the file (degrees for rotations)
    source: str = "<memory>"

    @property
    def names(self):
        return [j.name for j in self.joints]

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    @property
    def rate(self) -> float:
        return 1.0 / self.frame_time

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(f"{self.source}: no joint named {name!r}")

    def local_rotations(self) -> np.ndarray:
        """(frames, joints, 3, 3) rotation of each joint relative to its parent."""
        T, J = self.n_frames, len(self.joints)
        R = np.broadcast_to(np.eye(3), (T, J, 3, 3)).copy()
        for j, joint in enumerate(self.joints):
            for k, ch in enumerate(joint.channels):
                if ch.endswith("rotation"):
                    ang = np.radians(self.motion[:, joint.channel_start + k])
                    R[:, j] = R[:, j] @ axis_rotations(ch[0], ang)
        return R

    def local_translations(self) -> np.ndarray:
        """(frames, joints, 3). The root's position channels are its position (they replace
        the OFFSET on their axis, which exporters leave at zero); on any other joint position
        channels translate it from its OFFSET (offset + value), as Blender and most tools read
        them."""
        T, J = self.n_frames, len(self.joints)
        t = np.broadcast_to(np.stack([j.offset for j in self.joints]), (T, J, 3)).copy()
        for j, joint in enumerate(self.joints):
            for k, ch in enumerate(joint.channels):
                if ch.endswith("position"):
                    col = self.motion[:, joint.channel_start + k]
                    axis = "XYZ".index(ch[0])
                    if joint.parent < 0:
                        t[:, j, axis] = col
                    else:
                        t[:, j, axis] += col
        return t

    def forward_kinematics(self):
        """Global joint positions (frames, joints, 3) and rotations (frames, joints, 3, 3)."""
        R_loc = self.local_rotations()
        t_loc = self.local_translations()
        T, J = R_loc.shape[:2]
        R = np.empty_like(R_loc)
        p = np.empty((T, J, 3))
        for j, joint in enumerate(self.joints):
            if joint.parent < 0:
                R[:, j] = R_loc[:, j]
                p[:, j] = t_loc[:, j]
            else:
                P = joint.parent
                R[:, j] = R[:, P] @ R_loc[:, j]
                p[:, j] = p[:, P] + np.einsum("tij,tj->ti", R[:, P], t_loc[:, j])
        return p, R

    def end_site_positions(self, positions, rotations):
        """Global End Site positions {joint name: (frames, 3)}."""
        out = {}
        for j, joint in enumerate(self.joints):
            if joint.end_site is not None:
                out[joint.name] = positions[:, j] + rotations[:, j] @ joint.end_site
        return out


def axis_rotations(axis: str, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) about the named axis by ``angles`` (radians)."""
    c, s = np.cos(angles), np.sin(angles)
    R = np.zeros(np.shape(angles) + (3, 3))
    i = "XYZ".index(axis.upper())
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., j, k] = -s
    R[..., k, j] = s
    return R


class _Tokens:
    def __init__(self, text: str, source: str):
        self.source = source
        self.items = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            for tok in line.split():
                self.items.append((tok, lineno))
        self.pos = 0

    def error(self, msg, lineno=None):
        if lineno is None:
            lineno = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        return BVHError(f"{self.source}:{lineno}: {msg}")

    def next(self, what="a token"):
        if self.pos >= len(self.items):
            raise self.error(f"unexpected end of file, expected {what}")
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def expect(self, word):
        tok, line = self.next(repr(word))
        if tok.upper() != word.upper():
            raise self.error(f"expected {word!r}, found {tok!r}", line)
        return line

    def number(self, what):
        tok, line = self.next(what)
        try:
            return float(tok)
        except ValueError:
            raise self.error(f"expected a number for {what}, found {tok!r}", line) from None


def read_bvh(path) -> BVH:
    path = os.fspath(path)
    try:
        with open(path, "r", encoding="utf-8", errors="strict") as f:
            text = f.read()
    except UnicodeDecodeError as exc:
        raise BVHError(f"{path}: not a text BVH file ({exc})") from None
    return parse_bvh(text, path)


def parse_bvh(text: str, source: str = "<string>") -> BVH:
    tk = _Tokens(text, source)
    tk.expect("HIERARCHY")
    joints: list[BVHJoint] = []
    n_channels = 0

    def open_joint(parent: int):
        """Read a joint's header (name, OFFSET, CHANNELS); returns (index, next token)."""
        nonlocal n_channels
        name, _ = tk.next("a joint name")
        tk.expect("{")
        tk.expect("OFFSET")
        offset = np.array([tk.number(f"OFFSET of {name}") for _ in range(3)])
        joint = BVHJoint(name=name, parent=parent, offset=offset)
        joints.append(joint)
        tok = tk.next("CHANNELS")
        if tok[0].upper() == "CHANNELS":
            count_tok, cline = tk.next("a channel count")
            if not count_tok.isdigit():
                raise tk.error(f"channel count of {name} must be an integer, found {count_tok!r}", cline)
            for _ in range(int(count_tok)):
                ch, chline = tk.next("a channel name")
                if ch not in _CHANNELS:
                    raise tk.error(f"unknown channel {ch!r} in joint {name}", chline)
                joint.channels.append(ch)
            joint.channel_start = n_channels
            n_channels += len(joint.channels)
            tok = tk.next("JOINT, End Site or }")
        return len(joints) - 1, tok

    tok, line = tk.next("ROOT")
    if tok.upper() != "ROOT":
        raise tk.error(f"expected ROOT, found {tok!r}", line)
    # An explicit stack of open joints, not recursion: any depth of hierarchy parses.
    idx, (tok, line) = open_joint(-1)
    stack = [idx]
    while stack:
        joint = joints[stack[-1]]
        if tok == "}":
            stack.pop()
            if not stack:
                break
        elif tok.upper() == "JOINT":
            idx, (tok, line) = open_joint(stack[-1])
            stack.append(idx)
            continue
        elif tok.upper() == "END":
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            joint.end_site = np.array([tk.number(f"End Site OFFSET of {joint.name}") for _ in range(3)])
            tk.expect("}")
        else:
            raise tk.error(f"unexpected {tok!r} in joint {joint.name}", line)
        tok, line = tk.next("JOINT, End Site or }")
    tok, line = tk.next("MOTION")
    if tok.upper() != "MOTION":
        raise tk.error(f"expected MOTION after the hierarchy, found {tok!r}", line)
    tk.expect("Frames:")
    ftok, fline = tk.next("a frame count")
    if not ftok.isdigit():
        raise tk.error(f"frame count must be a non-negative integer, found {ftok!r}", fline)
    n_frames = int(ftok)
    tk.expect("Frame")
    tk.expect("Time:")
    frame_time = tk.number("Frame Time")
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise tk.error(f"Frame Time must be between {MIN_FRAME_TIME:g} and {MAX_FRAME_TIME:g} s "
                       f"(10 kHz .. 0.1 Hz), found {frame_time}")
    rest = tk.items[tk.pos:]
    need = n_frames * n_channels
    if len(rest) < need:
        last = rest[-1][1] if rest else tk.items[-1][1]
        raise tk.error(f"{n_frames} frames x {n_channels} channels need {need} numbers, "
                       f"found {len(rest)} (file truncated?)", last)
    if len(rest) > need:
        raise tk.error(f"more motion data than {n_frames} frames x {n_channels} channels", rest[need][1])
    try:
        motion = np.array([float(t) for t, _ in rest], dtype=np.float64)
    except ValueError:
        for t, ln in rest:
            try:
                float(t)
            except ValueError:
                raise tk.error(f"motion value {t!r} is not a number", ln) from None
        raise
    if not np.all(np.isfinite(motion)):
        bad = int(np.flatnonzero(~np.isfinite(motion))[0])
        raise tk.error("motion value is not finite", rest[bad][1])
    motion = motion.reshape(n_frames, n_channels)
    return BVH(joints=joints, frame_time=float(frame_time), motion=motion, source=source)


def _fmt(x: float) -> str:
    return f"{x:.6f}".rstrip("0").rstrip(".") if x == x else "nan"


def write_bvh(path, bvh: BVH) -> None:
    """Write ``bvh`` (degrees, as stored) atomically."""
    children = {i: [] for i in range(len(bvh.joints))}
    for i, j in enumerate(bvh.joints):
        if j.parent >= 0:
            children[j.parent].append(i)
    lines = ["HIERARCHY"]
    order = []
    # Depth-first with an explicit stack (no recursion limit on deep hierarchies):
    # ("open", joint, depth) writes the header and schedules the children and the close.
    todo = [("open", 0, 0)]
    while todo:
        what, i, depth = todo.pop()
        j = bvh.joints[i]
        ind = "\t" * depth
        if what == "close":
            if j.end_site is not None:
                lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{",
                              f"{ind}\t\tOFFSET {' '.join(_fmt(v) for v in j.end_site)}", f"{ind}\t}}"])
            lines.append(f"{ind}}}")
            continue
        order.append(j)
        lines.append(f"{ind}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}\tOFFSET {' '.join(_fmt(v) for v in j.offset)}")
        if j.channels:
            lines.append(f"{ind}\tCHANNELS {len(j.channels)} {' '.join(j.channels)}")
        todo.append(("close", i, depth))
        todo.extend(("open", c, depth + 1) for c in reversed(children[i]))

    # The file's channel columns follow the order joints appear in the written hierarchy.
    cols = np.concatenate([np.arange(j.channel_start, j.channel_start + len(j.channels))
                           for j in order]).astype(int)
    lines += ["MOTION", f"Frames: {bvh.n_frames}", f"Frame Time: {bvh.frame_time:.10f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in bvh.motion[:, cols]]
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, path)
