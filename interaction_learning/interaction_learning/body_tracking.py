"""Live 3-D body tracking in, position features at the model rate out, without ROS.

Sources (the ``skeleton_ingest`` node's ``input_type``):

* ``azure_kinect``: the Azure Kinect ROS driver's ``visualization_msgs/MarkerArray`` on
  ``/body_tracking_data``: one marker per joint, ``id = body_id * 100 + joint index`` of the 32
  k4abt joints (:data:`skeleton.K4ABT_JOINTS`, SDK order), pose in the header's frame.
  :func:`bodies_from_markers` groups them into bodies; a joint without a marker is untracked.
* ``skeleton3d``: ``interaction_msgs/Skeleton3D`` (names, positions, optional confidences).

Several bodies in view: :class:`~interaction_learning.partner_policy.PartnerPolicy` picks the
partner (whom the robot answers, with hysteresis). :class:`PositionIngestor` turns the
partner's joints into the model's features with the training code
(:func:`features.body_frame` fixed at the first frame, :meth:`BodyFrame.apply` per frame), holds
a joint whose confidence is low at its last confident position (tracking state INFERRED), and
resamples onto the model rate (:class:`ingest.RateGrid`).
"""
from __future__ import annotations

import numpy as np

from .contract import MODEL_RATE_HZ
from .features import body_frame
from .ingest import FrameRejected, RateGrid
from .skeleton import K4ABT_JOINTS

__all__ = ["bodies_from_markers", "JointHold", "PositionIngestor", "TRACKED",
           "INFERRED", "MARKER_ID_STRIDE", "check_rotation"]

MARKER_ID_STRIDE = 100   # Azure Kinect ROS driver: marker id = body_id * 100 + joint index
TRACKED, INFERRED = 1, 2  # = AgentPosture.TRACKING_TRACKED / TRACKING_INFERRED


def bodies_from_markers(ids, positions, n_joints: int = len(K4ABT_JOINTS),
                        stride: int = MARKER_ID_STRIDE) -> dict:
    """Group joint markers into bodies: ``ids`` (N,) int, ``positions`` (N, 3) ->
    {body_id: (positions (n_joints, 3) with NaN where no marker, present (n_joints,) bool)}.
    Markers with a joint index outside the table or non-finite positions are ignored."""
    ids = np.asarray(ids, dtype=np.int64)
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    body, joint = ids // stride, ids % stride
    ok = (ids >= 0) & (joint < n_joints) & np.all(np.isfinite(pos), axis=1)
    out = {}
    for b in np.unique(body[ok]):
        sel = ok & (body == b)
        P = np.full((n_joints, 3), np.nan)
        P[joint[sel]] = pos[sel]
        out[int(b)] = (P, ~np.isnan(P[:, 0]))
    return out


def check_rotation(R) -> np.ndarray:
    """``R`` as a proper rotation matrix (3, 3), or ValueError."""
    R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64).reshape(3, 3)
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError("up_rotation must be a proper rotation matrix (3 x 3, R R^T = I, det +1)")
    return R


class JointHold:
    """Joints whose confidence is below ``min_confidence`` (or whose position is NaN) held at
    their last confident position. ``update(positions (J, 3), confidences (J,))`` returns
    (positions (J, 3), TRACKED or INFERRED) or raises FrameRejected ("untracked") when under
    half the joints are confident or a joint has never been seen since ``reset()``."""

    def __init__(self, min_confidence: float = 0.5, names=None):
        self.min_confidence = float(min_confidence)
        self.names = names
        self.reset()

    def reset(self) -> None:
        self._held = None

    def update(self, q, c):
        good = (c >= self.min_confidence) & np.all(np.isfinite(q), axis=1)
        if good.sum() * 2 < len(good):
            raise FrameRejected("untracked", f"only {int(good.sum())} of {len(good)} joints "
                                             f"tracked")
        if self._held is None:
            if not good.all():
                bad = np.flatnonzero(~good)[:3]
                bad = [self.names[k] for k in bad] if self.names else bad.tolist()
                raise FrameRejected("untracked", f"joints {bad} not tracked yet (the first frame "
                                                 f"must have every joint)")
            self._held = np.array(q, dtype=np.float64)
        else:
            self._held[good] = q[good]
        return self._held.copy(), (TRACKED if good.all() else INFERRED)


class PositionIngestor:
    """A position skeleton stream in (names, (J, 3) positions, confidences, stamp), position
    features of the model's joints at ``rate`` Hz out.

    ``joint_names``: the model's partner joints in order (None: the first frame's joints);
    ``up_rotation`` (3, 3): from the input frame to a z-up frame (identity: the input is z up;
    a camera frame x right, y down, z forward needs e.g. rows (0, 0, 1), (-1, 0, 0),
    (0, -1, 0)); ``robot_position`` (3,) in the input frame: when given, the body frame's x
    points at the robot (the partner of the trained person, as in one-world-frame recordings);
    otherwise the body's forward direction (as NuiSI trains). A joint with confidence below
    ``min_confidence`` (or a NaN position) is held at its last confident position and the frame
    is INFERRED; a frame with under half the joints confident, or a joint never seen, is
    rejected. ``robot_view`` (:class:`~interaction_learning.robot_view.RobotView`, settable):
    the scene at the trained person's scale: the own-frame features scaled by it and the
    partner-relative channels of a ``partner_relative`` model appended to every output,
    computed from the same held joints in the input frame (before ``up_rotation``: the view's
    transform maps the input frame itself) and resampled on the same grid;
    ``robot_from_view``: the body frame's x points at the view's robot (its torso origin in the
    input frame, from the view's transform at the stream's first frame) instead of
    ``robot_position``. ``push`` returns ([(grid stamp ns, features (J*3,))], tracking state) or raises
    :class:`ingest.FrameRejected`."""

    def __init__(self, rate: float = MODEL_RATE_HZ, joint_names=None, up_rotation=None,
                 robot_position=None, min_confidence: float = 0.5, max_future: float = 1.0,
                 max_gap: float = 0.5, max_joints: int = 1000, robot_view=None,
                 robot_from_view=False):
        self.robot_view = robot_view
        self.robot_from_view = bool(robot_from_view)
        self.joint_names = None if joint_names is None else tuple(joint_names)
        self.R = R = check_rotation(up_rotation)
        self.robot = None if robot_position is None or len(robot_position) == 0 else \
            R @ np.asarray(robot_position, dtype=np.float64)
        self.hold = JointHold(min_confidence)
        self.max_future_ns = int(max_future * 1e9)
        self.max_joints = int(max_joints)
        self._grid = RateGrid(rate, max_gap)
        self._names = self._index = None
        self.reset()

    def reset(self) -> None:
        """Forget the body frame, the held joints and the grid (tracking loss)."""
        self._grid.reset()
        self.frame = None
        self.hold.reset()

    def covers(self, names) -> list:
        """The model joints missing from ``names`` (empty when the input covers the model)."""
        if self.joint_names is None:
            return []
        have = set(names)
        return [j for j in self.joint_names if j not in have]

    def _map(self, names):
        if self._names is not None and (names is self._names or names == self._names):
            return self._index
        if len(set(names)) != len(names):
            raise FrameRejected("joints", "joint names are not unique")
        if self.joint_names is None:
            self.joint_names = tuple(names)
        missing = self.covers(names)
        if missing:
            raise FrameRejected("joints", f"the stream lacks {len(missing)} joints the model "
                                          f"needs (first: {missing[:3]})")
        pos = {n: i for i, n in enumerate(names)}
        self._names, self._index = list(names), np.array([pos[j] for j in self.joint_names])
        return self._index

    def push(self, names, positions, confidences, stamp_ns: int, now_ns: int | None = None):
        names = list(names)
        if len(names) > self.max_joints:
            raise FrameRejected("size", f"{len(names)} joints (limit {self.max_joints})")
        p = np.asarray(positions, dtype=np.float64)
        if p.shape != (len(names), 3):
            raise FrameRejected("length_mismatch", f"{len(names)} joint names but positions of "
                                                   f"shape {p.shape}")
        c = np.ones(len(names)) if confidences is None or len(confidences) == 0 else \
            np.asarray(confidences, dtype=np.float64)
        if c.shape != (len(names),):
            raise FrameRejected("length_mismatch", f"{len(names)} joint names but {c.size} "
                                                   f"confidences")
        idx = self._map(names)
        if now_ns is not None and stamp_ns > now_ns + self.max_future_ns:
            raise FrameRejected("stamp_future", f"stamp is {(stamp_ns - now_ns) * 1e-9:.3f} s "
                                                f"in the future")
        last = self._grid.last_stamp
        if last is not None and stamp_ns <= last:
            raise FrameRejected("stamp_order", f"stamp {stamp_ns * 1e-9:.6f} s is not after the "
                                               f"previous {last * 1e-9:.6f} s")
        self.hold.names = self.joint_names
        held, state = self.hold.update(p[idx] @ self.R.T, c[idx])
        if self.frame is None:
            robot = self.robot
            if self.robot_from_view and self.robot_view is not None:
                robot = self.R @ self.robot_view.robot_origin()      # the transform's robot
            self.frame = body_frame(held, self.joint_names, None if robot is None else robot[None])
        values = self.frame.apply(held)
        if self.robot_view is not None:
            values = np.concatenate([self.robot_view.own(values),
                                     self.robot_view.apply(held @ self.R)])
        return self._grid.push(stamp_ns, values), state
