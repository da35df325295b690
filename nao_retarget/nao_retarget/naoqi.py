"""NAO's own driver interface (naoqi_driver2), the maths without rclpy.

naoqi_driver2 subscribes ``naoqi_bridge_msgs/JointAnglesWithSpeed`` on ``joint_angles`` and
hands it to ``ALMotion.setAngles(names, angles, speed)`` (``relative == 0``; ``changeAngles``
otherwise); it publishes the measured angles as ``sensor_msgs/JointState`` on ``joint_states``
and, on ``/diagnostics``, one ``DiagnosticStatus`` per joint named
``naoqi_driver_joints:<Joint>`` (``hardware_id`` = the joint) with the key/values
``Temperature`` (deg C), ``Stiffness`` (0..1), ``minAngle``, ``maxAngle``, ``maxVelocity``,
``maxTorque``; its level is OK below 68 deg C, WARN ("Hot") below 74, ERROR ("Too hot") above,
plus an aggregate ``naoqi_driver_joints:Status`` and battery / CPU statuses
(naoqi_driver2 ``src/converters/diagnostics.cpp``, ``src/subscribers/teleop.cpp``).

Here:

* :func:`speed_fraction` / :func:`speed_groups` / :func:`joint_angles_fields` - a
  safety-filtered command as the fields of JointAnglesWithSpeed messages (a few per command:
  :func:`speed_groups`). setAngles takes ONE speed per message, a
  fraction of every joint's maximum velocity; each joint then moves towards its target at
  ``speed * velocity_limit``. The speed is the largest ratio, over the joints commanded, of the
  velocity the safety filter allowed for this command to the joint's limit, so the joint that
  moves most (relative to its limit) reaches its target in one command period and no joint
  ever moves faster than the safety filter's ``velocity_scale * velocity_limit``.
* :func:`joint_health` / :func:`faulty_joints` - the driver's per-joint diagnostics parsed.
* :class:`MeasuredPosture` - the robot's joint_states: when the safety filter must restart
  from the measured posture (first state, states resumed after a gap, robot moved away from
  the commands: by hand, or a fall) and how far the robot lags its commands.
* :class:`SetAngles` - setAngles' semantics for the simulator: per joint a target and a rate;
  a new command replaces the old one for the joints it names.

Joint names, limits and velocity limits are :mod:`nao_retarget.nao_model`'s (the URDF's).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import nao_model as nm

__all__ = ["joint_angles_type", "MIN_SPEED", "speed_fraction", "speed_groups", "joint_angles_fields", "JointHealth", "joint_health",
           "faulty_joints", "MeasuredPosture", "SetAngles", "DIAGNOSTIC_PREFIX",
           "HOT_TEMPERATURE", "MIN_STIFFNESS"]

MIN_SPEED = 0.01                  # setAngles speed when nothing moves (0 is not a valid speed)
DIAGNOSTIC_PREFIX = "naoqi_driver_joints:"
HOT_TEMPERATURE = 68.0            # deg C: naoqi_driver2's WARN ("Hot") level
MIN_STIFFNESS = 0.5               # below: the joint is not stiff enough to follow commands

_LOWER, _UPPER, _VELOCITY = nm.limits()


def joint_angles_type():
    """naoqi_bridge_msgs/msg/JointAnglesWithSpeed, imported on demand (only the naoqi interface
    needs it); RuntimeError naming the package where it is not installed."""
    try:
        from naoqi_bridge_msgs.msg import JointAnglesWithSpeed
    except ImportError:
        raise RuntimeError("interface:=naoqi needs the ROS package naoqi_bridge_msgs "
                           "(naoqi_bridge_msgs/msg/JointAnglesWithSpeed, NAO's driver interface): "
                           "install ros-jazzy-naoqi-bridge-msgs, or build it with "
                           "../shared/ros2_tools/install.sh, and source its setup.bash") from None
    return JointAnglesWithSpeed


def speed_fraction(previous, command, dt: float, velocity_scale: float, mask=None) -> float:
    """The setAngles speed (fraction of each joint's velocity limit) of a command.

    ``previous``, ``command``: (24,) consecutive safety-filtered commands (JOINT_NAMES order),
    ``dt``: the wall-clock time between them (s) the safety filter credited, ``mask``: the
    joints sent (default all). Returns ``max_j |dq_j| / dt / v_max_j`` over the joints sent,
    within ``[min(MIN_SPEED, velocity_scale), velocity_scale]``: never above the safety
    filter's own bound, so under setAngles no joint moves faster than ``velocity_scale *
    v_max_j``; at least the speed at which every joint reaches its target within ``dt``."""
    if not 0 < velocity_scale <= 1:
        raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale!r}")
    floor = min(MIN_SPEED, velocity_scale)
    if not (dt > 0 and math.isfinite(dt)):
        return floor
    ratio = np.abs(np.asarray(command, float) - np.asarray(previous, float)) / (dt * _VELOCITY)
    if mask is not None:
        ratio = ratio[mask]
    s = float(np.max(ratio)) if ratio.size else 0.0
    if not math.isfinite(s):
        return floor
    return min(max(s, floor), float(velocity_scale))


def speed_groups(previous, command, dt: float, velocity_scale: float, mask=None,
                 max_groups: int = 4, spread: float = 2.0, measured=None):
    """The joints of one command split into at most ``max_groups`` JointAnglesWithSpeed
    messages, each with its own speed: [(mask (24,) bool, speed)].

    One speed per message makes every joint in it move at ``speed * v_max_j``: a wrist (24.6
    rad/s) sent with a shoulder that needs 40 % of its 8.3 rad/s would race at 9.8 rad/s to a
    target it needs 1 rad/s for, then stop (a jerk). ALMotion runs the setAngles of different
    joints as independent tasks, so the joints are grouped by the speed fraction each needs
    (:func:`speed_fraction` of that joint alone): within a group the fastest needs at most
    ``spread`` times the slowest's; the group's speed is its fastest's (so every joint reaches
    its target within ``dt``, none moves faster than ``velocity_scale * v_max``); beyond
    ``max_groups`` the last group takes all the rest. Joints that do not move end up in the
    last group at the least speed.

    ``measured`` (24,), the robot's own measured posture when fresh: a joint's speed is then
    also enough to close the distance from where the robot *is* to the target within ``dt``
    (the larger of the two, still at most ``velocity_scale``). From the previous command alone
    a robot that lags keeps its lag for ever (setAngles moves it exactly as fast as the
    commands move); from the measurement it catches up, never faster than the safety filter's
    bound."""
    floor = min(MIN_SPEED, velocity_scale)
    sel = np.ones(_VELOCITY.size, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if not (dt > 0 and math.isfinite(dt)):
        return [(sel.copy(), floor)] if sel.any() else []
    q = np.asarray(command, float)
    r = np.abs(q - np.asarray(previous, float)) / (dt * _VELOCITY)
    if measured is not None:
        r_meas = np.abs(q - np.asarray(measured, float)) / (dt * _VELOCITY)
        r = np.fmax(r, np.where(np.isfinite(r_meas), r_meas, 0.0))
    r = np.clip(np.where(np.isfinite(r), r, velocity_scale), floor, velocity_scale)
    order = [int(i) for i in np.argsort(-r, kind="stable") if sel[i]]
    groups = []
    while order:
        top = r[order[0]]
        if len(groups) == max_groups - 1:
            members, order = order, []
        else:
            n = next((k for k, i in enumerate(order) if r[i] < top / spread), len(order))
            members, order = order[:n], order[n:]
        g = np.zeros(_VELOCITY.size, dtype=bool)
        g[members] = True
        groups.append((g, float(top)))
    return groups


def joint_angles_fields(command, speed: float, mask=None):
    """(joint_names, joint_angles as float32 list, speed, relative=0) of one absolute
    JointAnglesWithSpeed: NAO names of the joints in ``mask`` (default all), angles clipped to
    the URDF limits *after* the float32 rounding of the message field."""
    q = np.asarray(command, dtype=np.float64)
    if q.shape != _LOWER.shape:
        raise ValueError(f"a command has {_LOWER.shape[0]} angles, got {q.shape}")
    idx = np.arange(q.size) if mask is None else np.flatnonzero(mask)
    a = np.clip(q[idx], _LOWER[idx], _UPPER[idx]).astype(np.float32)
    # float32 rounding may step just outside a limit: pull such angles back inside.
    lo, hi = _LOWER[idx].astype(np.float32), _UPPER[idx].astype(np.float32)
    a = np.where(a.astype(np.float64) < _LOWER[idx], np.nextafter(lo, np.float32(np.inf)), a)
    a = np.where(a.astype(np.float64) > _UPPER[idx], np.nextafter(hi, np.float32(-np.inf)), a)
    if not 0 < speed <= 1:
        raise ValueError(f"setAngles speed must be in (0, 1], got {speed!r}")
    return [nm.JOINT_NAMES[i] for i in idx], a.tolist(), float(speed), 0


@dataclass(frozen=True)
class JointHealth:
    temperature: float      # deg C (nan: not reported)
    stiffness: float        # 0..1 (nan: not reported)
    level: int              # DiagnosticStatus level (0 OK, 1 WARN, 2 ERROR, 3 STALE)
    message: str


def _number(values, key):
    for kv in values:
        if kv.key == key:
            try:
                return float(kv.value)
            except (TypeError, ValueError):
                return math.nan
    return math.nan


def joint_health(statuses) -> dict:
    """{NAO joint: JointHealth} from the statuses of a DiagnosticArray (naoqi_driver2's
    ``naoqi_driver_joints:<Joint>`` statuses; others, e.g. the battery, are ignored; so are
    names that are not NAO joints, like the hands, which this project does not command)."""
    out = {}
    for st in statuses:
        name = st.name
        if not name.startswith(DIAGNOSTIC_PREFIX):
            continue
        joint = name[len(DIAGNOSTIC_PREFIX):] or st.hardware_id
        if joint not in nm.JOINT_NAMES:
            continue
        out[joint] = JointHealth(_number(st.values, "Temperature"), _number(st.values, "Stiffness"),
                                 int.from_bytes(st.level, "little") if isinstance(st.level, bytes)
                                 else int(st.level), st.message)
    return out


def faulty_joints(health: dict, hot_temperature: float = HOT_TEMPERATURE,
                  min_stiffness: float = MIN_STIFFNESS) -> dict:
    """{joint: reason} of the joints that must not be commanded: hot (the driver's level WARN
    or worse, or ``temperature >= hot_temperature``) or not stiff (``stiffness <
    min_stiffness``: the motor does not hold; commanding it would only wind the target up)."""
    out = {}
    for j, h in health.items():
        if h.level >= 1 or h.temperature >= hot_temperature:
            out[j] = f"hot ({h.temperature:g} deg C, {h.message or 'level %d' % h.level})"
        elif h.stiffness < min_stiffness:
            out[j] = f"not stiff (stiffness {h.stiffness:g})"
    return out


class MeasuredPosture:
    """The robot's measured joint angles (its ``joint_states``) and what they mean for the
    commands. Times are monotonic wall-clock seconds (never message stamps).

    Parameters
    ----------
    timeout : seconds without a state after which the states count as stopped (commands stop).
    resync_bound : rad; a joint measured this far from its last command means the robot was
        moved (by hand, a fall, another controller): the commands restart from the measurement.
    lag_bound : rad; a lag beyond it (but under ``resync_bound``) is worth a warning.
    """

    def __init__(self, timeout: float = 0.5, resync_bound: float = 1.0, lag_bound: float = 0.2):
        if not (timeout > 0 and resync_bound > lag_bound > 0):
            raise ValueError("need timeout > 0 and resync_bound > lag_bound > 0")
        self.timeout, self.resync_bound, self.lag_bound = float(timeout), float(resync_bound), float(lag_bound)
        self.q = None               # (24,) last measured posture, JOINT_NAMES order
        self.t = None               # monotonic time it arrived
        self._index = {n: i for i, n in enumerate(nm.JOINT_NAMES)}
        self._stale = True          # no state yet, or states stopped: the next one restarts

    def update(self, names, positions, now: float) -> bool:
        """A joint_states message at ``now``; returns True when it restarts the stream (the
        first one, or the first after a gap longer than ``timeout``). Joints it does not
        name keep their last value; a message without every NAO joint before the first
        complete one is ignored (False). Non-finite values are ignored."""
        q = np.full(len(nm.JOINT_NAMES), np.nan) if self.q is None else self.q.copy()
        for n, v in zip(names, positions):
            i = self._index.get(n)
            if i is not None and math.isfinite(v):
                q[i] = v
        if not np.all(np.isfinite(q)):
            return False
        restarted = self._stale or self.t is None or now - self.t > self.timeout
        self.q, self.t, self._stale = q, float(now), False
        return restarted

    def fresh(self, now: float) -> bool:
        """Whether the last state is at most ``timeout`` old (else mark the stream stopped)."""
        ok = self.t is not None and now - self.t <= self.timeout
        if not ok:
            self._stale = True
        return ok

    def deviation(self, recent, mask=None):
        """(largest over the joints in ``mask`` of the distance from the measured angle to the
        range the ``recent`` commands (k, 24) or (24,) span, its joint name). A robot following
        with a delay is somewhere on the way its last few commands went: that is not off; a
        joint pushed (or blocked) away from that way is."""
        d = self.deviations(recent, mask)
        k = int(np.argmax(d))
        return float(d[k]), nm.JOINT_NAMES[k]

    def deviations(self, recent, mask=None) -> np.ndarray:
        """(24,) per joint: the distance :meth:`deviation` takes the largest of (0 outside ``mask``)."""
        c = np.atleast_2d(np.asarray(recent, float))
        d = np.maximum(np.maximum(c.min(axis=0) - self.q, self.q - c.max(axis=0)), 0.0)
        return d if mask is None else np.where(mask, d, 0.0)


class SetAngles:
    """ALMotion.setAngles as the simulator models it: each joint moves towards its target at
    ``speed * velocity_limit`` (a constant rate; ALMotion's own smoothing of the start and end
    is not modelled); a new command replaces the target and speed of the joints it names, the
    others keep theirs. ``names``: the joints driven (NAO names), ``start``: where they are."""

    def __init__(self, names, start):
        self.names = list(names)
        self._index = {n: i for i, n in enumerate(self.names)}
        lo, hi, vel = nm.limits(self.names)
        self.lower, self.upper, self.velocity = lo, hi, vel
        self.reference = np.clip(np.asarray(start, dtype=np.float64), lo, hi)
        self.target = self.reference.copy()
        self.rate = np.zeros_like(self.reference)

    def command(self, names, angles, speed: float, relative: int = 0) -> list:
        """One JointAnglesWithSpeed; returns the names it rejected (unknown, non-finite; a
        speed outside (0, 1] rejects the whole message, as ALMotion does)."""
        if not (0 < speed <= 1) or len(names) != len(angles):
            return list(names)
        bad = []
        for n, a in zip(names, angles):
            if n in nm.COUPLED:       # RHipYawPitch: moved by its leader's motor (one motor)
                continue
            i = self._index.get(n)
            if i is None or not math.isfinite(a):
                bad.append(n)
                continue
            t = self.reference[i] + a if relative else a
            self.target[i] = min(max(t, self.lower[i]), self.upper[i])
            self.rate[i] = speed * self.velocity[i]
        return bad

    def step(self, dt: float) -> np.ndarray:
        """Advance ``dt`` seconds; returns the reference (the joints' setpoints)."""
        if dt > 0:
            step = self.rate * dt
            self.reference += np.clip(self.target - self.reference, -step, step)
        return self.reference.copy()
