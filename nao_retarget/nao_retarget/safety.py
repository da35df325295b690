"""Robot safety on the command output, in wall-clock time: joint limits, velocity and
acceleration limits over the *elapsed* time between commands, finite values, and a smooth way
to the rest posture.

Nothing here reads a message stamp: the caller passes a monotonic clock reading (the node
passes ``time.monotonic()``), so responses whose stamps jump, run backwards or arrive faster
than they advance can never make NAO move faster than its limits. No rclpy.
"""
from __future__ import annotations

import math

import numpy as np

from . import nao_model as nm

__all__ = ["SafetyFilter"]

# Calls closer together than this are credited no motion (the velocity of a step of 1e-9 s
# would be mostly rounding error).
_MIN_DT = 1e-6


class SafetyFilter:
    """Commands (24,) in ``nao_model.JOINT_NAMES`` order in, safe commands out.

    Parameters
    ----------
    velocity_scale : fraction of NAO's joint velocity limits (``nao_model``, the one source).
    margin : the joint limits are shrunk by this much, rad.
    acceleration_time : seconds to reach the scaled velocity limit from rest; sets the
        acceleration limit ``max_speed / acceleration_time`` (rad/s^2; NAO's documentation gives
        no acceleration limits, so this is a smoothness bound of ours). 0 disables it.
    max_dt : the most elapsed time one command may be credited with, s. After a longer silence
        the robot has come to rest at the last command, so the next command starts from zero
        velocity and moves at most ``max_speed * max_dt`` (never a jump across the range).

    Guarantees, for the sequence of calls ``q_k = f(target_k, now_k)`` with any targets
    (NaN, inf, 1e300 included) and any clock readings (equal, tiny steps, NaN, backwards):

    * ``q_k`` is finite and within ``[lower, upper]``;
    * ``|q_k - q_{k-1}| <= max_speed * max(now_k - now_{k-1}, 0)`` per joint (elapsed wall time
      between the two calls, whatever stamps the targets carried); for a joint :meth:`hold` put
      at a measured angle ``q`` taken at time ``t``, ``q_{k-1}`` is that ``q`` and ``now_{k-1}``
      is ``t`` (the time before the measurement is not credited);
    * with the acceleration limit, the command velocity ``v_k = (q_k - q_{k-1}) / dt_k``
      changes by at most ``max_acceleration * dt_k`` per call (from 0 after a silence longer
      than ``max_dt`` or a reset), and the joint never runs into a limit faster than it can brake;
    * the follower of a coupled pair (RHipYawPitch) always equals its leader.

    A non-finite target component is replaced by the joint's last command (the joint brakes
    smoothly to a hold). Call :meth:`reset` with the robot's measured posture before the
    first command (default: the rest posture).
    """

    def __init__(self, velocity_scale: float = 0.5, margin: float = 0.01,
                 acceleration_time: float = 0.1, max_dt: float = 0.2):
        if not 0 < velocity_scale <= 1:
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale!r}")
        if not (acceleration_time >= 0 and math.isfinite(acceleration_time)):
            raise ValueError(f"acceleration_time must be >= 0 s, got {acceleration_time!r}")
        if not (max_dt > 0 and math.isfinite(max_dt)):
            raise ValueError(f"max_dt must be a positive number of seconds, got {max_dt!r}")
        lo, hi, vel = nm.limits()
        self.lower, self.upper = lo + margin, hi - margin
        self.max_speed = vel * float(velocity_scale)
        self.max_acceleration = (self.max_speed / acceleration_time if acceleration_time > 0
                                 else np.full_like(self.max_speed, np.inf))
        self._limit_accel = acceleration_time > 0
        self.max_dt = float(max_dt)
        self._follow = [(nm.JOINT_NAMES.index(f), nm.JOINT_NAMES.index(l)) for f, l in nm.COUPLED.items()]
        self.rest = np.clip(np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES]), self.lower, self.upper)
        self.last_dt = 0.0
        self.reset()

    def reset(self, q=None) -> None:
        """Start from posture ``q`` (default rest) at rest; the next call is credited no time."""
        q = self.rest if q is None else np.asarray(q, dtype=np.float64)
        if q.shape != self.rest.shape or not np.all(np.isfinite(q)):
            raise ValueError(f"reset posture must be {self.rest.shape[0]} finite angles")
        self.last = np.clip(q, self.lower, self.upper)
        for f, l in self._follow:
            self.last[f] = self.last[l]
        self.velocity = np.zeros_like(self.last)
        self._t = None
        self._held_at = np.full_like(self.last, -np.inf)    # per joint: hold() time, until the next call

    def hold(self, mask, q, t=None) -> None:
        """Joints in ``mask`` (bool (24,)) start again from ``q`` at rest, ``q`` as measured at
        monotonic time ``t`` (joints the caller stopped commanding, e.g. a hot joint, follow the
        robot, so they resume from where they are, without a jump). The next call credits them
        only the time since ``t`` (none when ``t`` is None): their command stays within
        ``max_speed * (now - t)`` of the measured angle and accelerates from rest from there,
        not from the filter's previous call, which came before the measurement."""
        mask = np.asarray(mask, dtype=bool)
        q = np.asarray(q, dtype=np.float64)
        ok = mask & np.isfinite(q)
        self.last[ok] = np.clip(q[ok], self.lower[ok], self.upper[ok])
        self.velocity[ok] = 0.0
        self._held_at[ok] = float(t) if t is not None and math.isfinite(t) else np.inf
        for f, l in self._follow:
            self.last[f], self.velocity[f], self._held_at[f] = self.last[l], self.velocity[l], self._held_at[l]

    def _brake(self, distance, dt):
        """Largest speed towards something ``distance`` away that can still stop before it
        after moving for ``dt`` (discrete-time braking bound)."""
        a = self.max_acceleration
        adt = a * dt
        return np.sqrt(adt * adt + 2.0 * a * np.maximum(distance, 0.0)) - adt

    def __call__(self, q_cmd, now: float) -> np.ndarray:
        """One command: ``q_cmd`` (24,) target, ``now`` monotonic clock reading [s]."""
        q = np.array(q_cmd, dtype=np.float64, copy=True).reshape(-1)
        if q.shape != self.last.shape:
            q = self.last.copy()          # a wrong-sized command is no command: hold
        bad = ~np.isfinite(q)
        if bad.any():
            q[bad] = self.last[bad]
        np.clip(q, self.lower, self.upper, out=q)
        for f, l in self._follow:
            q[f] = q[l]
        now = float(now)
        if self._t is None or not math.isfinite(now):
            elapsed = 0.0
        else:
            elapsed = max(now - self._t, 0.0)
        if math.isfinite(now) and (self._t is None or now > self._t):
            self._t = now
        if elapsed > self.max_dt:
            self.velocity[:] = 0.0        # held the last command for long: the robot is at rest
            elapsed = self.max_dt
        if elapsed < _MIN_DT:
            self.last_dt = 0.0
            return self.last.copy()
        self.last_dt = elapsed
        # Per joint: a held joint is credited only the time since its measurement.
        dt = np.minimum(elapsed, np.maximum(now - self._held_at, 0.0))
        frozen = dt < _MIN_DT
        dt[frozen] = elapsed              # (any positive dt: these joints stay where they are)
        self._held_at.fill(-np.inf)
        vmax = self.max_speed
        err = q - self.last
        v = err / dt
        if self._limit_accel:
            # Soft: do not overshoot the target if it stayed put.
            v = np.sign(err) * np.minimum(np.abs(v), self._brake(np.abs(err), dt))
            # Hard: speed, acceleration, and never into a joint limit faster than it can brake.
            lo = np.maximum(np.maximum(-vmax, -self._brake(self.last - self.lower, dt)),
                            self.velocity - self.max_acceleration * dt)
            hi = np.minimum(np.minimum(vmax, self._brake(self.upper - self.last, dt)),
                            self.velocity + self.max_acceleration * dt)
            hi = np.maximum(hi, lo)       # empty only by rounding: the braking bounds keep it feasible
            v = np.clip(v, lo, hi)
        v = np.clip(v, -vmax, vmax)
        v[frozen] = 0.0
        out = np.clip(self.last + v * dt, self.lower, self.upper)
        for f, l in self._follow:
            out[f] = out[l]
        self.velocity = (out - self.last) / dt
        self.last = out
        return out.copy()

    def towards_rest(self, now: float) -> np.ndarray:
        """One limited step towards the rest posture."""
        return self(self.rest, now)
