"""Rigid transforms and a tf tree, without rclpy or tf2 (tf2_ros is not in the venv; the nodes
feed :class:`TfTree` from tf2_msgs/TFMessage on /tf and /tf_static, see
``nodes/tf_listener.py``).

Conventions are ROS's: a transform stamped ``parent`` -> ``child`` (``header.frame_id``,
``child_frame_id``) is the child frame's origin and orientation in the parent frame, so it maps
points of the child frame into the parent frame, ``p_parent = R p_child + t``; seven numbers
[x y z qx qy qz qw] (the order of ``static_transform_publisher`` and of the ``partner_to_robot``
parameters) give it directly.

:meth:`TfTree.lookup` (target, source) composes the chain source -> common ancestor -> target:
the transform that maps points of ``source`` into ``target``. Departures from tf2's buffer: the
latest transform of every edge is used (no interpolation in time, no history), and staleness is
judged per edge: a dynamic (/tf) edge whose stamp is more than ``max_age`` older than the time
asked for makes the lookup fail (static edges never go stale).
"""
from __future__ import annotations

import numpy as np

__all__ = ["Transform", "parse_transform", "TfTree", "TfLookupError", "IDENTITY"]

IDENTITY = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class Transform:
    """A rigid transform ``p -> R p + t`` (``R`` (3, 3), ``t`` (3,))."""

    __slots__ = ("R", "t")

    def __init__(self, R=None, t=None):
        self.R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
        self.t = np.zeros(3) if t is None else np.asarray(t, dtype=np.float64)

    @classmethod
    def from_xyz_quat(cls, xyz, quat, what="transform") -> "Transform":
        """Translation (3,) and quaternion (x, y, z, w); a ValueError naming ``what`` for a
        non-finite value or a quaternion far from unit length (it is normalised otherwise)."""
        v = np.concatenate([np.asarray(xyz, dtype=np.float64).ravel(),
                            np.asarray(quat, dtype=np.float64).ravel()])
        if v.shape != (7,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{what} must be 7 finite numbers [x y z qx qy qz qw], "
                             f"got {v.tolist()[:8]}")
        q = v[3:]
        n = np.linalg.norm(q)
        if not 0.9 < n < 1.1:
            raise ValueError(f"{what}: quaternion {q.tolist()} is not unit length ({n:.3g})")
        return cls(_quat_matrix(q / n), v[:3])

    def apply(self, points) -> np.ndarray:
        """Points (..., 3) of the source frame -> the target frame."""
        return np.asarray(points, dtype=np.float64) @ self.R.T + self.t

    def __matmul__(self, other: "Transform") -> "Transform":
        """``self @ other``: first ``other``, then ``self``."""
        return Transform(self.R @ other.R, self.R @ other.t + self.t)

    def inverse(self) -> "Transform":
        return Transform(self.R.T, -self.R.T @ self.t)

    def as_tuple(self) -> tuple:
        return self.R, self.t


def parse_transform(values, what="partner_to_robot") -> tuple:
    """[x, y, z, qx, qy, qz, qw] -> (R (3, 3), t (3,)); a ValueError naming ``what`` and the
    problem."""
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.shape != (7,):
        raise ValueError(f"{what} must be 7 finite numbers [x y z qx qy qz qw], "
                         f"got {list(np.asarray(values).ravel())[:8]}")
    return Transform.from_xyz_quat(v[:3], v[3:], what).as_tuple()


class TfLookupError(LookupError):
    """No transform between two frames (unknown frame, not connected, stale edge): the message
    says which."""


class TfTree:
    """The latest transform of every parent -> child edge. ``set(parent, child, transform,
    stamp_ns, static)`` adds or replaces the child's edge (a frame has one parent; a child
    re-parented replaces its old edge, as tf2 does); ``lookup(target, source, at_ns, max_age)``
    (see the module docstring)."""

    def __init__(self):
        self.edges = {}          # child -> (parent, Transform, stamp_ns, static)

    def set(self, parent: str, child: str, transform: Transform, stamp_ns: int = 0,
            static: bool = False) -> None:
        parent, child = str(parent).lstrip("/"), str(child).lstrip("/")
        if not parent or not child or parent == child:
            raise ValueError(f"tf: bad edge {parent!r} -> {child!r}")
        self.edges[child] = (parent, transform, int(stamp_ns), bool(static))

    def frames(self) -> set:
        return set(self.edges) | {p for p, *_ in self.edges.values()}

    def _chain(self, frame):
        """[(frame, edge), ...] from ``frame`` up to its root (cycle-safe)."""
        out, seen = [], {frame}
        while frame in self.edges:
            edge = self.edges[frame]
            out.append((frame, edge))
            frame = edge[0]
            if frame in seen:
                raise TfLookupError(f"tf: frames form a loop at {frame!r}")
            seen.add(frame)
        return out, frame

    def lookup(self, target: str, source: str, at_ns: int | None = None,
               max_age: float | None = None) -> Transform:
        """The transform mapping points of ``source`` into ``target``; TfLookupError naming the
        frame for an unknown frame, two unconnected trees or (with ``at_ns`` and ``max_age`` s)
        a dynamic edge older than ``max_age`` at ``at_ns``."""
        target, source = str(target).lstrip("/"), str(source).lstrip("/")
        known = self.frames()
        for f in (target, source):
            if f not in known:
                raise TfLookupError(f"tf: frame {f!r} is not in the tree (known: "
                                    f"{', '.join(sorted(known)[:8]) or 'none yet'})")
        up_s, root_s = self._chain(source)
        up_t, root_t = self._chain(target)
        if root_s != root_t:
            raise TfLookupError(f"tf: {source!r} and {target!r} are not connected (roots "
                                f"{root_s!r} and {root_t!r})")
        path_t = [f for f, _ in up_t] + [root_t]
        path_s = [f for f, _ in up_s] + [root_s]
        lca = next(f for f in path_s if f in path_t)           # the lowest common ancestor
        return (self._to_ancestor(up_t, path_t.index(lca), at_ns, max_age).inverse()
                @ self._to_ancestor(up_s, path_s.index(lca), at_ns, max_age))

    def _to_ancestor(self, chain, n, at_ns, max_age) -> Transform:
        """The first ``n`` edges of ``chain`` composed: the frame -> its n-th ancestor."""
        T = Transform()
        for frame, (parent, tr, stamp, static) in chain[:n]:
            self._check_age(frame, parent, stamp, static, at_ns, max_age)
            T = tr @ T
        return T

    @staticmethod
    def _check_age(frame, parent, stamp, static, at_ns, max_age):
        if static or at_ns is None or max_age is None:
            return
        age = (int(at_ns) - stamp) * 1e-9
        if age > max_age:
            raise TfLookupError(f"tf: the transform {parent!r} -> {frame!r} is {age:.3f} s old "
                                f"(max_age {max_age:g} s)")
