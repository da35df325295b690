"""Servo-lag compensation at the robot boundary: the head and arm commands lead the IK's
posture by its velocity times ``lead`` seconds (no rclpy).

Why: a position servo answers a moving setpoint late, so the robot's hands trail their IK
targets (on the simulated NAO, by how much with and without a lead: doc/anticipation.md).
q_cmd = q_ik + lead * dq_ik/dt on the head and arms cancels the lag of a first-order servo
exactly on a constant-velocity motion and so leaves the model's response untouched, unlike the
model's own ``lookahead``, which forecasts the partner.

The legs are never led: the balance IK's support constraints hold for its posture, not for an
extrapolated one. The velocity is the finite difference of two consecutive IK postures over the
stream's period; the safety filter downstream still bounds every command's velocity and
acceleration, so a lead can never move the robot faster than the limits allow."""
from __future__ import annotations

import numpy as np

from . import nao_model as nm

__all__ = ["VelocityLead", "SIM_SERVO_LEAD"]

# The lead that cancels the simulated NAO's servo lag (nao_sim at 30 Hz; the main job's default,
# interaction_bringup's pipeline.launch.py lead:=auto with robot:=sim). A real NAO's is to be
# measured.
SIM_SERVO_LEAD = 0.15


class VelocityLead:
    """``lead`` (s, >= 0; 0 = off) on the joints named ``joints`` (default the head and arms) of
    postures in ``nm.JOINT_NAMES`` order. ``__call__(q, dt)`` returns the led posture (a new
    array); ``reset()`` forgets the previous posture (after a rest or a resync: no velocity from
    a jump)."""

    def __init__(self, lead: float = 0.0, joints=None):
        lead = float(lead)
        if not (np.isfinite(lead) and 0.0 <= lead <= 1.0):
            raise ValueError(f"lead must be in [0, 1] s, got {lead!r}")
        names = nm.UPPER_BODY_JOINTS if joints is None else list(joints)
        unknown = sorted(set(names) - set(nm.JOINT_NAMES))
        if unknown:
            raise ValueError(f"lead: unknown joints {unknown}")
        self.lead = lead
        self.mask = np.isin(nm.JOINT_NAMES, names)
        self._prev = None

    def reset(self) -> None:
        self._prev = None

    def __call__(self, q, dt: float) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        out = q.copy()
        if self.lead > 0.0 and self._prev is not None and dt > 0.0:
            m = self.mask
            out[m] += (self.lead / dt) * (q[m] - self._prev[m])
        self._prev = q.copy()
        return out
