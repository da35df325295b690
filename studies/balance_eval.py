"""Did the simulated NAO keep its balance? Measures on MuJoCo states of the floating-base model.

:class:`BalanceMonitor` is fed MuJoCo states (live from :class:`.sim.NaoSim`, or rebuilt from a
recording with :func:`qpos_from_state`) and reports per trial:

* ``fell``: the torso tilted more than ``tilt_limit`` from upright, or a body other than the feet
  (and the ``allowed_contacts`` bodies, e.g. knees when a behaviour kneels on purpose) touched the
  floor; ``fell_reason`` and ``fell_time`` say which and when;
* ``min_support_margin_cm``: the smallest distance of the CoM's ground projection inside the
  support polygon (convex hull of the sole corners on the floor; negative = outside), over the
  samples that had one; ``support_lost``: some sample had fewer than three sole corners down;
* ``foot_slip_cm``: the largest horizontal displacement of a sole from where it stood at
  :meth:`BalanceMonitor.start`;
* ``hand_error_cm``: median world-frame distance of the hands to their targets (the torso-frame
  human targets placed at the desired torso height and tilt and the torso's actual x, y, as the
  balance IK places them); ``hand_error_p95_cm`` too.

The criterion is static (CoM over the polygon), which is what the balance IK enforces; the
robot moves slowly enough for it (its accelerations are bounded by the velocity limits).
"""
from __future__ import annotations

import mujoco
import numpy as np

from nao_retarget.balance import SupportPolygon

__all__ = ["BalanceMonitor", "qpos_from_state", "FOOT_BODIES"]

FOOT_BODIES = ("l_ankle", "r_ankle")
_SOLES = ("l_sole", "r_sole")
_HANDS = {"left_hand": "l_gripper", "right_hand": "r_gripper"}


def qpos_from_state(model, base, joint_positions: dict) -> np.ndarray:
    """MuJoCo qpos of the floating model from a torso placement ``base`` (x, y, z, qw, qx, qy, qz)
    and joint angles by name (unknown names are an error)."""
    q = model.qpos0.copy()
    q[:7] = base
    for name, value in joint_positions.items():
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise ValueError(f"unknown joint {name!r} in the NAO state")
        q[model.jnt_qposadr[j]] = value
    return q


class BalanceMonitor:
    """See the module docstring. ``tilt_limit`` [rad]; ``contact_height`` [m]: a sole corner this
    close to the floor is part of the support polygon."""

    def __init__(self, model, tilt_limit=0.6, allowed_contacts=(), contact_height=0.005):
        if model.nq < 7 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError("BalanceMonitor needs the floating-base model (free joint on the torso)")
        self.model = model
        self.tilt_limit, self.contact_height = float(tilt_limit), float(contact_height)
        body = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
        site = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
        self.torso = body("torso")
        self.floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        feet = {body(n) for n in FOOT_BODIES}
        allowed = feet | {body(n) for n in allowed_contacts}
        if -1 in allowed:
            raise ValueError(f"unknown body in allowed_contacts {allowed_contacts!r}")
        self.forbidden = np.array([model.geom_bodyid[g] not in allowed for g in range(model.ngeom)])
        self.forbidden[self.floor] = False
        self.foot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in feet
                           and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        s = np.array([[1, 1, -1], [1, -1, -1], [-1, 1, -1], [-1, -1, -1]], dtype=float)
        self._corners = [s * model.geom_size[g] for g in self.foot_geoms]
        self.soles = [site(n) for n in _SOLES]
        self.hands = {k: site(n) for k, n in _HANDS.items()}
        self._data = None
        self.reset()

    def reset(self):
        self.sole0 = None
        self.fell, self.fell_reason, self.fell_time = False, "", None
        self.margins, self.slips, self.tilts, self.hand_errors = [], [], [], []

    def start(self, data):
        """Remember where the soles stand (the reference for the slip)."""
        self.sole0 = np.array([data.site_xpos[s][:2] for s in self.soles])

    def support_polygon(self, data):
        pts = []
        for g, c in zip(self.foot_geoms, self._corners):
            w = data.geom_xpos[g] + c @ data.geom_xmat[g].reshape(3, 3).T
            pts.append(w[w[:, 2] < self.contact_height, :2])
        pts = np.vstack(pts)
        return SupportPolygon(pts) if len(pts) >= 3 else None

    def update(self, data, t, targets=None, rotation=None, torso_height=None):
        """One sample at time ``t`` (s). ``data`` after mj_forward / mj_step (contacts current).
        ``targets``: torso-frame IK targets (HumanToNao), placed with the desired ``rotation``
        and ``torso_height`` for the hand error."""
        if self.sole0 is None:
            self.start(data)
        R = data.xmat[self.torso].reshape(3, 3)
        tilt = float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))
        self.tilts.append(tilt)
        touching = []
        for i in range(data.ncon):
            c = data.contact[i]
            g = c.geom2 if c.geom1 == self.floor else c.geom1 if c.geom2 == self.floor else -1
            if g >= 0 and self.forbidden[g]:
                touching.append(mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, self.model.geom_bodyid[g]))
        if not self.fell and (tilt > self.tilt_limit or touching):
            self.fell, self.fell_time = True, float(t)
            self.fell_reason = (f"torso tilt {np.degrees(tilt):.0f} deg" if tilt > self.tilt_limit
                                else f"{sorted(set(touching))} on the floor")
        poly = self.support_polygon(data)
        com = data.subtree_com[self.torso]
        self.margins.append(poly.margin(com) if poly is not None else -np.inf)
        sole = np.array([data.site_xpos[s][:2] for s in self.soles])
        self.slips.append(float(np.max(np.linalg.norm(sole - self.sole0, axis=1))))
        if targets is not None:
            Rd = np.eye(3) if rotation is None else rotation
            origin = np.array([data.xpos[self.torso][0], data.xpos[self.torso][1],
                               data.xpos[self.torso][2] if torso_height is None else torso_height])
            for k, s in self.hands.items():
                if k in targets:
                    self.hand_errors.append(float(np.linalg.norm(origin + Rd @ targets[k][0] - data.site_xpos[s])))

    def summary(self) -> dict:
        h = np.asarray(self.hand_errors)
        m = np.asarray(self.margins)
        lost = bool(np.any(~np.isfinite(m)))
        m = m[np.isfinite(m)]
        return {"floating": True, "fell": bool(self.fell), "fell_reason": self.fell_reason,
                "fell_time_s": self.fell_time,
                "min_support_margin_cm": round(100 * float(m.min()), 2) if len(m) else None,
                "support_lost": lost,
                "foot_slip_cm": round(100 * float(max(self.slips, default=0.0)), 2),
                "hand_error_cm": round(100 * float(np.median(h)), 2) if len(h) else None,
                "hand_error_p95_cm": round(100 * float(np.percentile(h, 95)), 2) if len(h) else None,
                "max_tilt_deg": round(float(np.degrees(max(self.tilts, default=0.0))), 1),
                "samples": len(self.margins)}
