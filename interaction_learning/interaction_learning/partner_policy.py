"""Whom the robot answers when several people are in view, without ROS.

Every multi-person input (ROS4HRI bodies, Azure Kinect bodies, several Skeleton3D bodies) gives
:meth:`PartnerPolicy.update` the bodies it sees at one instant: ``{body id: position (3,)}``,
each body's reference point (hip midpoint or joint centroid) in the robot's frame (x forward,
y left, z up; :func:`robot_frame_points` converts an input frame). The policy answers with a
:class:`Decision`: the followed body (or None), the person it belongs to, why, and whether the
partner changed (the models' filters must restart) or only its id did (same person).

Eligible bodies: a finite position in front of the robot (x > 0) within ``max_distance`` (m,
horizontal; 0: no limit) and ``field_of_view`` (full angle, rad, centred on x; 2 pi: all
around, behind included); with ``mode`` ``engaged``
also a person whose engagement is ENGAGED; with ``mode`` ``fixed`` only ``fixed_id``, wherever
it is (the user named it).

Hysteresis, so that a passer-by or a bystander never takes the robot over:

* the followed body is kept while it stays eligible, however near another body comes;
* a followed body that is not seen or leaves the zone is kept for ``keep_time`` s before it is
  released, and for ``occluded_keep_time`` s while another tracked body stands between the
  robot and where it was last seen (within ``occlusion_width`` m of that line of sight: a
  passer-by walking between hides the partner for longer than a detector's dropout);
* a candidate takes over only once nobody is followed, and only after it has been the best
  eligible body continuously for ``hold_time`` s (a passer-by crossing the view does not
  qualify while the partner is kept); the only body in view is followed at once (there is
  nobody to tell it from);
* an id change of the same person (the detector re-identifies a body: the followed id vanishes
  and a new id appears within ``max_jump`` m of where it was, or two ids swap) continues the
  follow under the new id without a restart. A followed id whose position jumps by more than
  ``max_jump`` between two consecutive updates is treated as not seen in that update (a swap is
  resolved by the position, not the id). A candidate's new id where another candidate just
  vanished keeps that candidate's time (ids that flicker still win hold_time).

Times are the caller's clock in seconds (the node's wall clock), never message stamps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PartnerPolicy", "Decision", "MODES", "REASONS", "robot_frame_points",
           "NOBODY", "NEAREST", "ENGAGED", "FIXED", "HELD", "ID_CHANGE"]

MODES = ("nearest", "engaged", "fixed")
# = interaction_msgs/FollowedPartner.REASON_*
NOBODY, NEAREST, ENGAGED, FIXED, HELD, ID_CHANGE = range(6)
REASONS = ("nobody", "nearest", "engaged", "fixed", "held", "id_change")
ENGAGED_LEVEL = 3            # hri_msgs/EngagementLevel.ENGAGED


@dataclass
class Decision:
    """One update's outcome. ``body``: the followed body id (None: nobody); ``person``: its
    person id ('' when unknown); ``reason``: one of :data:`REASONS`' indices; ``detail``: a
    sentence saying why; ``changed``: the followed partner is another person than before (or
    nobody now): the consumer restarts its filters; ``renamed``: the same person under a new id;
    ``candidates``: the eligible bodies, nearest first; ``distance``: the followed body's
    horizontal distance, m (NaN when nobody or not seen)."""
    body: str | None
    person: str = ""
    reason: int = NOBODY
    detail: str = ""
    changed: bool = False
    renamed: bool = False
    candidates: list = field(default_factory=list)
    distance: float = math.nan

    def key(self) -> tuple:
        """What a published message would say (publish again when it changes)."""
        return (self.body, self.person, self.reason)


def robot_frame_points(points, robot_position=(0.0, 0.0, 0.0), robot_yaw: float = 0.0):
    """Points (..., 3) of a z-up frame -> the robot's frame (x forward), given the robot's
    position in that frame and its heading ``robot_yaw`` (rad about z, 0 = the frame's x)."""
    c, s = math.cos(robot_yaw), math.sin(robot_yaw)
    d = np.asarray(points, dtype=np.float64) - np.asarray(robot_position, dtype=np.float64)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], -1)


class PartnerPolicy:
    """Whom to answer (see the module docstring). Hyper-parameters: ``mode``, ``fixed_id``,
    ``max_distance`` (m), ``field_of_view`` (rad, full angle, up to 2 pi), ``hold_time`` (s),
    ``keep_time`` (s), ``max_jump`` (m), ``max_bodies`` (bodies beyond this many, the farthest,
    are not considered: a flood of detections cannot make the update slow),
    ``occluded_keep_time`` (s, at least ``keep_time``), ``occlusion_width`` (m)."""

    def __init__(self, mode: str = "nearest", fixed_id: str = "", max_distance: float = 2.5,
                 field_of_view: float = math.radians(120.0), hold_time: float = 0.5,
                 keep_time: float = 0.5, max_jump: float = 0.4, max_bodies: int = 10,
                 occluded_keep_time: float = 2.0, occlusion_width: float = 0.4):
        if mode not in MODES:
            raise ValueError(f"partner policy mode must be one of {list(MODES)}, got {mode!r}")
        if mode == "fixed" and not str(fixed_id):
            raise ValueError("partner policy mode 'fixed' needs a body id")
        for name, v in (("max_distance", max_distance), ("hold_time", hold_time),
                        ("keep_time", keep_time), ("max_jump", max_jump),
                        ("occluded_keep_time", occluded_keep_time),
                        ("occlusion_width", occlusion_width)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"partner policy {name} must be a finite number >= 0, got {v!r}")
        if not 0 < field_of_view <= 2 * math.pi:
            raise ValueError(f"partner policy field_of_view must be in (0, 2 pi] rad, got "
                             f"{field_of_view!r}")
        if int(max_bodies) < 1:
            raise ValueError(f"partner policy max_bodies must be >= 1, got {max_bodies!r}")
        self.mode, self.fixed_id = mode, str(fixed_id)
        self.max_distance, self.field_of_view = float(max_distance), float(field_of_view)
        self.hold_time, self.keep_time = float(hold_time), float(keep_time)
        self.max_jump, self.max_bodies = float(max_jump), int(max_bodies)
        self.occluded_keep_time = max(float(occluded_keep_time), self.keep_time)
        self.occlusion_width = float(occlusion_width)
        self.reset()

    def reset(self) -> None:
        """Nobody followed, no candidate history."""
        self.current = None
        self._last_seen = -math.inf      # time the followed body was last eligible
        self._last_pos = None            # its position then
        self._since = {}                 # candidate id -> time it became eligible (continuously)
        self._prev = {}                  # every body's position in the previous update
        self.ignored = {}                # why bodies were not eligible in the last update

    # -- eligibility ----------------------------------------------------------------------------
    def _why_not(self, body, p, engaged) -> str | None:
        if p is None or not np.all(np.isfinite(p)):
            return "no finite position"
        if self.mode == "fixed":             # the id named: wherever it is
            return None if body == self.fixed_id else f"not the fixed id {self.fixed_id!r}"
        d = math.hypot(p[0], p[1])
        if self.max_distance > 0 and d > self.max_distance:
            return f"{d:.2f} m away (max_distance {self.max_distance:g} m)"
        if self.field_of_view < 2 * math.pi and (p[0] <= 0 or abs(math.atan2(p[1], p[0]))
                                                  > self.field_of_view / 2):
            return (f"outside the field of view ({math.degrees(math.atan2(p[1], p[0])):.0f} deg, "
                    f"field_of_view {math.degrees(self.field_of_view):.0f} deg)")
        if self.mode == "engaged" and body not in engaged:
            return "its person is not ENGAGED"
        return None

    def update(self, now: float, bodies: dict, persons: dict | None = None,
               engagement: dict | None = None) -> Decision:
        """One update at time ``now`` (s). ``bodies``: {id: position (3,) in the robot's frame,
        or None when the id is tracked but its position unknown}; ``persons``: {body id: person
        id}; ``engagement``: {person id: hri_msgs EngagementLevel value}."""
        persons = {str(b): str(p) for b, p in (persons or {}).items()}
        engagement = engagement or {}
        engaged = {b for b, pid in persons.items() if engagement.get(pid) == ENGAGED_LEVEL}
        pos = {}
        for b, p in bodies.items():
            p = None if p is None else np.asarray(p, dtype=np.float64).reshape(3)
            pos[str(b)] = p if p is not None and np.all(np.isfinite(p)) else None
        dist = {b: (math.hypot(p[0], p[1]) if p is not None else math.inf) for b, p in pos.items()}
        if len(pos) > self.max_bodies:          # keep the nearest max_bodies
            pos = {b: pos[b] for b in sorted(pos, key=lambda b: (dist[b], b))[:self.max_bodies]}
        self.ignored, eligible = {}, {}
        for b, p in pos.items():
            why = self._why_not(b, p, engaged)
            if why is None:
                eligible[b] = dist[b]
            else:
                self.ignored[b] = why
        prev, self._prev = self._prev, {b: p for b, p in pos.items() if p is not None}
        cur = self.current
        # a followed id that jumped is not itself in this update (ids swapped): unseen
        if cur in eligible and cur in prev and np.linalg.norm(pos[cur] - prev[cur]) > self.max_jump:
            self.ignored[cur] = (f"jumped {np.linalg.norm(pos[cur] - prev[cur]):.2f} m "
                                 f"(max_jump {self.max_jump:g} m)")
            del eligible[cur]
        # a candidate's time: since it became eligible, or since the candidate it continues did
        # (a vanished candidate's id reappearing as a new id where it was: flickering ids)
        since, vanished = {}, [c for c in self._since if c not in eligible and c in prev]
        for b in eligible:
            if b in self._since:
                since[b] = self._since[b]
                continue
            since[b] = now
            for c in vanished:
                if b not in prev and np.linalg.norm(pos[b] - prev[c]) <= self.max_jump:
                    since[b] = self._since[c]
                    break
        self._since = since
        order = sorted(eligible, key=lambda b: (eligible[b], b))
        mode_reason = {"nearest": NEAREST, "engaged": ENGAGED, "fixed": FIXED}[self.mode]

        def decide(body, why, detail, changed=False, renamed=False):
            return Decision(body, persons.get(body, "") if body is not None else "", why, detail,
                            changed, renamed, order, eligible.get(body, math.nan))

        left = ""
        if cur is not None:
            if cur in eligible:
                self._last_seen, self._last_pos = now, pos[cur]
                return decide(cur, mode_reason, f"following body {cur}, {eligible[cur]:.2f} m away")
            what = self.ignored.get(cur, "not tracked")
            hidden_by = self._occluder(pos, cur)
            keep = self.occluded_keep_time if hidden_by else self.keep_time
            if hidden_by:
                what += f", hidden behind body {hidden_by}"
            if now - self._last_seen <= keep:
                # the same person under another id: an eligible body where the followed one was
                # that is new or itself jumped there (a re-identification or a swap)
                for b in order:
                    if b != cur and self._continues(pos[b], prev.get(b)):
                        self.current, self._last_seen, self._last_pos = b, now, pos[b]
                        self._since.pop(cur, None)
                        return decide(b, ID_CHANGE, f"body {cur} continues as body {b} (a new "
                                                    f"id where it was)", renamed=True)
                return decide(cur, HELD, f"keeping body {cur} ({what}) for up to {keep:g} s")
            self.current, self._last_pos = None, None
            left = f"body {cur} left ({what} for over {keep:g} s)"
        for b in order[:1]:         # only the best body may take over, once it won hold_time
            waited = now - self._since[b]
            alone = len(pos) == 1   # the only body in view: nobody to tell it from
            if alone or waited >= self.hold_time - 1e-9:
                self.current, self._last_seen, self._last_pos = b, now, pos[b]
                return decide(b, mode_reason, f"following body {b}, the best eligible "
                                              f"({eligible[b]:.2f} m away) for {waited:.2f} s"
                              + (f"; {left}" if left else ""), changed=True)
        if left:
            return Decision(None, "", NOBODY, left, True, False, order)
        if order:
            return Decision(None, "", NOBODY, f"body {order[0]} is a candidate for "
                                              f"{now - self._since[order[0]]:.2f} s (hold_time "
                                              f"{self.hold_time:g} s)", False, False, order)
        return Decision(None, "", NOBODY, self._nobody_detail(), False, False, order)

    def _occluder(self, pos, cur):
        """A tracked body between the robot and the followed body's last position (nearer, and
        within occlusion_width of the line of sight), or None."""
        last = self._last_pos
        if last is None:
            return None
        r = math.hypot(last[0], last[1])
        if r < 1e-9:
            return None
        u = last[:2] / r
        for b, p in pos.items():
            if b == cur or p is None:
                continue
            along = float(p[:2] @ u)
            if 0 < along < r and abs(u[0] * p[1] - u[1] * p[0]) < self.occlusion_width:
                return b
        return None

    def _continues(self, p, prev) -> bool:
        """Whether a body at ``p`` (previously at ``prev``, None: new) continues the followed
        body last seen at ``_last_pos``."""
        if self._last_pos is None or np.linalg.norm(p - self._last_pos) > self.max_jump:
            return False
        return prev is None or np.linalg.norm(p - prev) > self.max_jump

    def _nobody_detail(self) -> str:
        if not self.ignored:
            return "no body tracked"
        b, why = next(iter(sorted(self.ignored.items())))
        more = f" (and {len(self.ignored) - 1} more)" if len(self.ignored) > 1 else ""
        return f"no eligible body: {b} {why}{more}"
