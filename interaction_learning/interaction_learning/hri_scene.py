"""A recorded partner as the people a ROS4HRI body detector would see, without ROS: the scene
behind the detector stand-in (``hri_body_stream``).

:func:`load_partner` reads a recording (the interchange ``.npz`` or a Skeleton3D bag, as
``import_skeletons`` writes them) as the partner's joint track. :class:`Scene` places it in the
robot's reference frame (x forward, y left, z up) ``partner_distance`` m in front of the robot,
facing it, and adds the scenario's other people and events:

* a passer-by (the partner's first pose, rigid) walking across the robot's view along
  x = ``passer_distance`` at ``passer_speed`` m/s from ``passer_at`` s; with
  ``passer_occludes`` the partner is untracked while the passer-by hides them (closer to the
  robot and within ``occlusion_width`` m of the line of sight);
* a bystander standing still (the partner's first pose) ``bystander_offset`` m beside the
  partner (+y);
* id changes: from each time in ``id_changes`` the partner is tracked under a new id;
* occlusions: (start, duration) windows in which the partner is not tracked;
* the partner leaving at ``leave_at`` s (untracked from then) and a new partner stepping in at
  ``new_partner_at`` s (the recording from its start, ``new_partner_offset`` m beside where the
  partner stood).

:meth:`Scene.frame` gives each tracked body of one frame: its id, its ``body_<id>`` pose (the hip
midpoint, x the body's forward direction) and its joints, all in the reference frame. Ids are 5
lowercase letters as the ROS4HRI detectors draw them, from a seeded generator.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from . import ros4hri

__all__ = ["Track", "load_partner", "Scene", "Body", "body_pose"]


@dataclass
class Track:
    """A person's joint track: ``positions`` (T, J, 3) m, z up, ``names`` (J,), ``times`` (T,) s
    from 0 at the recording's rate."""
    positions: np.ndarray
    names: tuple
    times: np.ndarray

    @property
    def rate(self) -> float:
        return float((len(self.times) - 1) / (self.times[-1] - self.times[0]))


def load_partner(path, rate: float = 10.0) -> Track:
    """The partner's track of a recording: an interchange ``.npz`` (resampled to ``rate`` Hz) or
    a Skeleton3D bag (its /human/skeleton stream, at its own stamps). Errors name the file."""
    path = os.fspath(path)
    if path.endswith(".npz"):
        from .importers import interchange
        trial = interchange.load(path, rate=rate)[0]
        return Track(np.asarray(trial.partner, float), tuple(trial.partner_joints),
                     np.asarray(trial.times, float) - trial.times[0])
    from .bagio import read_demonstration_bag
    d = read_demonstration_bag(path)
    s = d.opponent_skeleton
    if s is None:
        raise ValueError(f"{path}: no Skeleton3D partner stream (/human/skeleton) in this bag")
    t = (np.asarray(s.stamps_ns, np.int64) - int(s.stamps_ns[0])) * 1e-9
    return Track(np.asarray(s.positions, float), tuple(s.names), t)


def _link_columns(names) -> dict:
    """{link: column of ``names``} for the ROS4HRI links the track carries (the first alias of
    each link's table row that is present), plus ``body`` (a pelvis column or None)."""
    idx = {n: i for i, n in enumerate(names)}
    out = {}
    for link, aliases in ros4hri.LINK_JOINTS.items():
        for a in (link,) + aliases:
            if a in idx:
                out[link] = idx[a]
                break
    return out


def body_pose(joints: dict):
    """``body_<id>``'s origin and rotation (3, 3; columns x forward, y left, z up) from a body's
    joints {link: (3,)}: the hip midpoint (the ``body`` joint, else the mean of the joints) and
    the horizontal forward direction from the shoulders (left x up)."""
    origin = joints["body"] if "body" in joints else np.mean(list(joints.values()), axis=0)
    x = np.array([1.0, 0.0, 0.0])
    if "l_shoulder" in joints and "r_shoulder" in joints:
        left = joints["l_shoulder"] - joints["r_shoulder"]
        left[2] = 0.0
        n = np.linalg.norm(left)
        if n > 1e-9:
            x = np.cross(left / n, [0.0, 0.0, 1.0])
    z = np.array([0.0, 0.0, 1.0])
    return np.asarray(origin, float), np.stack([x, np.cross(z, x), z], axis=1)


@dataclass
class Body:
    """One tracked body in one frame: ``id``, ``origin`` (3,) and ``rotation`` (3, 3) of
    ``body_<id>`` and ``joints`` {link: (3,)} in the reference frame; ``role`` (partner, passer,
    bystander, new_partner)."""
    id: str
    origin: np.ndarray
    rotation: np.ndarray
    joints: dict
    role: str


def _yaw(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class Scene:
    """The scenario (see the module docstring); every time is seconds from the stream's start."""
    track: Track
    partner_distance: float = 1.2
    floor_z: float = 0.0
    passer_at: float | None = None
    passer_distance: float = 1.5
    passer_speed: float = 1.2
    passer_occludes: bool = True
    occlusion_width: float = 0.25
    bystander_offset: float | None = None
    id_changes: tuple = ()
    occlusions: tuple = ()
    leave_at: float | None = None
    new_partner_at: float | None = None
    new_partner_offset: float = -0.6
    swap_at: float | None = None
    flicker: bool = False
    extra_bodies: int = 0
    far_body: float | None = None
    loops: int = 1
    seed: int = 0
    links: dict = field(init=False)

    def __post_init__(self):
        self.links = _link_columns(self.track.names)
        if not self.links:
            raise ValueError(f"the recording's joints {list(self.track.names)[:5]} include no "
                             f"ROS4HRI link ({', '.join(ros4hri.LINKS)})")
        rng = np.random.default_rng(self.seed)
        letters = np.array(list("abcdefghijklmnopqrstuvwxyz"))
        self._ids = ["".join(rng.choice(letters, 5))
                     for _ in range(6 + len(self.id_changes) + self.extra_bodies)]
        # extra standing people 1-4 m away in front; the far body straight ahead
        self._extra = [(rng.uniform(1.0, 4.0), rng.uniform(-1.5, 1.5)) for _ in range(self.extra_bodies)]
        # the partner placed facing the robot, its first hip point partner_distance ahead
        first = self._joints(0)
        o, R = body_pose(first)
        yaw = math.atan2(R[1, 0], R[0, 0])
        self._R = _yaw(math.pi - yaw)              # its forward direction -> -x (the robot)
        self._t = np.array([self.partner_distance, 0.0, -self.floor_z]) - self._R @ o * [1, 1, 0]
        self._t[2] = -self.floor_z
        self.n_frames = len(self.track.times) * int(self.loops)
        self.period = 1.0 / self.track.rate

    def _joints(self, k) -> dict:
        P = self.track.positions[k % len(self.track.times)]
        return {link: P[i].copy() for link, i in self.links.items()}

    def partner_positions(self, k) -> np.ndarray:
        """The partner's recorded joints (J, 3) of frame ``k`` in the reference frame (what a
        Skeleton3D of the placed partner carries)."""
        P = self.track.positions[k % len(self.track.times)]
        return P @ self._R.T + self._t

    def _placed(self, joints, offset=(0.0, 0.0, 0.0)) -> dict:
        off = np.asarray(offset, float)
        return {n: self._R @ p + self._t + off for n, p in joints.items()}

    def _body(self, bid, joints, role) -> Body:
        o, R = body_pose(joints)
        return Body(bid, o, R, joints, role)

    def partner_id(self, t: float) -> str:
        if self.swap_at is not None and t >= self.swap_at:
            return self._ids[2]                  # the bystander's id
        if self.flicker and int(round(t / self.period)) % 2:
            return self._ids[4]
        n = sum(1 for c in self.id_changes if t >= c)
        return self._ids[0] if n == 0 else self._ids[5 + n]

    @property
    def passer_id(self) -> str:
        return self._ids[1]

    def bystander_id(self, t: float = 0.0) -> str:
        if self.swap_at is not None and t >= self.swap_at:
            return self._ids[0]
        return self._ids[2]

    @property
    def new_partner_id(self) -> str:
        return self._ids[3]

    def frame(self, k: int) -> list:
        """The tracked bodies of frame ``k`` (time ``k * period``)."""
        t = k * self.period
        bodies = []
        partner = self._placed(self._joints(k))
        visible = not any(s <= t < s + d for s, d in self.occlusions)
        if self.leave_at is not None and t >= self.leave_at:
            visible = False
        if self.passer_at is not None and t >= self.passer_at:
            y = 3.0 - self.passer_speed * (t - self.passer_at)
            if y > -3.0:
                o0, _ = body_pose(self._placed(self._joints(0)))
                shift = np.array([self.passer_distance - o0[0], y - o0[1], 0.0])
                # the passer-by faces its walking direction (-y): its own rigid copy, turned
                first = self._joints(0)
                fo, fR = body_pose(first)
                turn = _yaw(-math.pi / 2 - math.atan2(fR[1, 0], fR[0, 0]))
                joints = {n: turn @ (p - fo) + o0 + shift for n, p in first.items()}
                bodies.append(self._body(self.passer_id, joints, "passer"))
                if self.passer_occludes and visible:
                    po, _ = body_pose(partner)
                    q = o0 + shift                        # passer's hip point
                    # lateral distance of the passer-by from the robot -> partner sight line
                    u = po[:2] / max(np.linalg.norm(po[:2]), 1e-9)
                    lateral = abs(u[0] * q[1] - u[1] * q[0])
                    if lateral < self.occlusion_width and q[:2] @ u < po[:2] @ u:
                        visible = False
        if visible:
            bodies.append(self._body(self.partner_id(t), partner, "partner"))
        if self.bystander_offset is not None:
            joints = self._placed(self._joints(0), (0.0, self.bystander_offset, 0.0))
            bodies.append(self._body(self.bystander_id(t), joints, "bystander"))
        if self.new_partner_at is not None and t >= self.new_partner_at:
            j = int(round((t - self.new_partner_at) / self.period))
            joints = self._placed(self._joints(j), (0.0, self.new_partner_offset, 0.0))
            bodies.append(self._body(self.new_partner_id, joints, "new_partner"))
        first = self._joints(0)
        fo, _ = body_pose(first)
        spots = list(self._extra) + ([(self.far_body, 0.0)] if self.far_body is not None else [])
        for i, (x, y) in enumerate(spots):
            q = np.array([x, y, 0.0])
            joints = {n: self._R @ (p - fo) + q + [0.0, 0.0, (self._R @ fo + self._t)[2]]
                      for n, p in first.items()}
            role = "far" if i >= len(self._extra) else "extra"
            bid = self._ids[6 + len(self.id_changes) + i] if role == "extra" else self._ids[5]
            bodies.append(self._body(bid, joints, role))
        return bodies
