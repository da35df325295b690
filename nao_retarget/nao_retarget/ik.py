"""Weighted damped-least-squares IK for NAO on Pinocchio (built from :func:`nao_model.urdf`).

Targets are positions (and, where given, orientations) of the hands, ankles and head in the
torso frame. The decision variables are the 23 independent joints: RHipYawPitch is tied to
LHipYawPitch (one motor) through the selection matrix ``S`` (q = S v), so the coupling holds
exactly at every iterate. Each iteration solves

    (J_v^T W J_v + lambda I) dv = J_v^T W e,   J_v = J S,

with the step norm capped, then projects v onto the joint limits (box). Warm-started from the
previous solution, bounded iterations, early exit on a small step; the result always carries
the per-target residuals and a success flag. An unreachable target gives the least-squares
best posture within the limits, never NaN.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import nao_model as nm

__all__ = ["NaoIK", "IKResult", "TARGET_FRAMES"]

# Target name -> Pinocchio frame.
TARGET_FRAMES = {"left_hand": "l_gripper", "right_hand": "r_gripper",
                 "left_foot": "l_ankle", "right_foot": "r_ankle", "head": "gaze"}


@dataclass
class IKResult:
    q: np.ndarray                  # (24,) in nao_model.JOINT_NAMES order
    position_residuals: dict       # target -> metres
    orientation_residuals: dict    # target -> radians (targets with an orientation)
    iterations: int
    success: bool


class NaoIK:
    """IK solver. ``weights``: target -> position weight; ``orientation_weights``: target ->
    weight of its orientation (used when a target has a rotation); ``damping`` lambda;
    ``max_iterations``; ``tolerance`` on the weighted step [rad]; ``max_step`` [rad]."""

    def __init__(self, weights=None, orientation_weights=None, damping=1e-4, max_iterations=8,
                 tolerance=1e-5, max_step=0.4, success_tolerance=0.01, reseed_threshold=0.05):
        self.weights = {"left_hand": 1.0, "right_hand": 1.0, "left_foot": 1.0, "right_foot": 1.0,
                        "head": 0.2}
        self.weights.update(weights or {})
        self.orientation_weights = {"left_foot": 0.05, "right_foot": 0.05, "head": 0.05}
        self.orientation_weights.update(orientation_weights or {})
        for k, v in list(self.weights.items()) + list(self.orientation_weights.items()):
            if k not in TARGET_FRAMES or not (v >= 0 and np.isfinite(v)):
                raise ValueError(f"bad IK weight {k}={v!r} (targets: {list(TARGET_FRAMES)})")
        self.damping, self.max_iterations = float(damping), int(max_iterations)
        self.tolerance, self.max_step = float(tolerance), float(max_step)
        self.success_tolerance = float(success_tolerance)
        self.reseed_threshold = float(reseed_threshold)
        self.model = pin.buildModelFromXML(nm.urdf())
        self.data = self.model.createData()
        # Pinocchio's q order -> our JOINT_NAMES order.
        self.q_index = np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in nm.JOINT_NAMES])
        self.v_index = np.array([self.model.joints[self.model.getJointId(n)].idx_v for n in nm.JOINT_NAMES])
        self.variables = list(nm.ACTUATED_JOINTS)
        S = np.zeros((len(nm.JOINT_NAMES), len(self.variables)))
        for i, name in enumerate(nm.JOINT_NAMES):
            S[i, self.variables.index(nm.COUPLED.get(name, name))] = 1.0
        self.S = S
        # S in Pinocchio's velocity order, for Jacobian columns.
        self.S_pin = np.zeros((self.model.nv, len(self.variables)))
        self.S_pin[self.v_index] = S
        lo, hi, vel = nm.limits(self.variables)
        self.lower, self.upper, self.velocity = lo, hi, vel
        self.frame_ids = {k: self.model.getFrameId(f) for k, f in TARGET_FRAMES.items()}
        self._qpin = pin.neutral(self.model)
        self._eye = np.eye(len(self.variables))

    # -- conversions --------------------------------------------------------------------------
    def full(self, v: np.ndarray) -> np.ndarray:
        """(23,) variables -> (24,) joint angles in JOINT_NAMES order."""
        return self.S @ v

    def variables_of(self, q: np.ndarray) -> np.ndarray:
        """(24,) -> (23,) (the follower is dropped: its leader carries the value)."""
        return np.asarray(q)[[nm.JOINT_NAMES.index(n) for n in self.variables]]

    def _pin_q(self, v):
        self._qpin[self.q_index] = self.S @ v
        return self._qpin

    def forward(self, q: np.ndarray) -> dict:
        """Frame placements (pos (3,), R (3, 3)) of the targets for joint angles q (24,)."""
        qp = pin.neutral(self.model)
        qp[self.q_index] = q
        pin.framesForwardKinematics(self.model, self.data, qp)
        return {k: (self.data.oMf[f].translation.copy(), self.data.oMf[f].rotation.copy())
                for k, f in self.frame_ids.items()}

    def jacobian(self, v: np.ndarray, target: str) -> np.ndarray:
        """(6, 23) Jacobian of a target frame w.r.t. the variables (world-aligned, at the frame)."""
        qp = self._pin_q(v)
        pin.computeJointJacobians(self.model, self.data, qp)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, self.frame_ids[target],
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return J @ self.S_pin

    # -- solve --------------------------------------------------------------------------------
    def solve(self, targets: dict, q0: np.ndarray | None = None) -> IKResult:
        """``targets``: name -> (position (3,), rotation (3, 3) or None). ``q0``: warm start
        (24,), default the rest posture.

        Local IK from the warm start first. If a target is missed (e.g. the start is on the
        wrong side of a joint limit, or an arm hangs straight at a singularity), it is re-solved
        from seeds that aim each upper arm at its target with the elbow bent to the target's
        distance, and the best result is kept. With a warm start (``q0`` given: tracking) the
        re-seeding happens only for a gross miss (> ``reseed_threshold``), so a target that is
        simply out of NAO's reach costs no more than the local solve."""
        for k in targets:
            if k not in TARGET_FRAMES:
                raise ValueError(f"unknown IK target {k!r} (known: {list(TARGET_FRAMES)})")
        cold = q0 is None
        if cold:
            q0 = np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES])
        best = self._solve(targets, q0)
        if best.success or (not cold and self._worst(best) < self.reseed_threshold):
            return best
        # Cold: a thorough search. Tracking: one bounded retry, so a frame's cost stays small.
        seeds = [best.q] + list(self._arm_seeds(targets, best.q))
        iterations = max(60, 4 * self.max_iterations)
        if not cold:
            seeds, iterations = seeds[1:2], 2 * self.max_iterations
        for seed in seeds:
            r = self._solve(targets, seed, iterations)
            if self._cost(r) < self._cost(best):
                best = r
            if best.success:
                break
        return best

    def _worst(self, r: IKResult) -> float:
        return max((v for k, v in r.position_residuals.items() if self.weights.get(k, 0) > 0), default=0.0)

    def _cost(self, r: IKResult) -> float:
        return sum(self.weights.get(k, 0.0) * v for k, v in r.position_residuals.items())

    def _arm_seeds(self, targets, q):
        """Seeds with both upper arms aimed at their hand targets (see ``solve``)."""
        a, b = nm.UPPER_ARM_LENGTH, nm.FOREARM_LENGTH
        for elbow_yaw, swing in ((-1.2, 1), (0.0, 1), (-2.0, 1), (1.0, 1), (-1.2, -1), (0.0, -1),
                                 (2.0, 1), (-0.6, -1), (1.6, -1)):
            seed = np.array(q, dtype=float)
            for side, key, sgn in (("L", "left_hand", 1.0), ("R", "right_hand", -1.0)):
                if key not in targets:
                    continue
                d = targets[key][0] - nm.LIMB_ROOTS[key]
                r = float(np.linalg.norm(d))
                if r < 1e-6:
                    continue
                d = d / r
                c = np.clip((a * a + b * b - r * r) / (2 * a * b), -1.0, 1.0)
                bend = np.pi - np.arccos(c)                 # elbow flexion for this distance
                alpha = np.arcsin(np.clip(b * np.sin(bend) / max(r, 1e-6), -1, 1))
                pitch = np.arctan2(-d[2], d[0])
                roll = np.arcsin(np.clip(d[1], -1, 1)) + swing * sgn * 0.5 * alpha
                idx = {n: nm.JOINT_NAMES.index(f"{side}{n}") for n in
                       ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll")}
                seed[idx["ShoulderPitch"]] = pitch
                seed[idx["ShoulderRoll"]] = roll
                seed[idx["ElbowYaw"]] = sgn * elbow_yaw
                seed[idx["ElbowRoll"]] = -sgn * max(bend, 0.1)
            yield seed

    def _solve(self, targets: dict, q0: np.ndarray, max_iterations=None) -> IKResult:
        v = np.clip(self.variables_of(q0), self.lower, self.upper)
        names = [k for k in targets if self.weights.get(k, 0) > 0 or
                 (targets[k][1] is not None and self.orientation_weights.get(k, 0) > 0)]
        it = 0
        model, data = self.model, self.data
        for it in range(1, (max_iterations or self.max_iterations) + 1):
            qp = self._pin_q(v)
            pin.computeJointJacobians(model, data, qp)
            pin.updateFramePlacements(model, data)
            rows_J, rows_e, rows_w = [], [], []
            for k in names:
                pos, rot = targets[k]
                fid = self.frame_ids[k]
                M = data.oMf[fid]
                J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) @ self.S_pin
                w = self.weights.get(k, 0.0)
                if w > 0:
                    rows_J.append(J[:3])
                    rows_e.append(pos - M.translation)
                    rows_w.append(np.full(3, w))
                wo = self.orientation_weights.get(k, 0.0)
                if rot is not None and wo > 0:
                    rows_J.append(J[3:])
                    rows_e.append(pin.log3(rot @ M.rotation.T))
                    rows_w.append(np.full(3, wo))
            J = np.vstack(rows_J)
            e = np.concatenate(rows_e)
            w = np.concatenate(rows_w)
            if np.max(np.abs(e)) < 1e-4:     # every target met to 0.1 mm / 0.1 mrad
                break
            JtW = J.T * w
            dv = np.linalg.solve(JtW @ J + self.damping * self._eye, JtW @ e)
            n = np.linalg.norm(dv)
            if n > self.max_step:
                dv *= self.max_step / n
            v_new = np.clip(v + dv, self.lower, self.upper)
            step = np.linalg.norm(v_new - v)
            v = v_new
            if step < self.tolerance:
                break
        q = self.full(v)
        placements = self.forward(q)
        pres = {k: float(np.linalg.norm(targets[k][0] - placements[k][0])) for k in targets}
        ores = {k: float(np.linalg.norm(pin.log3(targets[k][1] @ placements[k][1].T)))
                for k in targets if targets[k][1] is not None}
        ok = all(r < self.success_tolerance for k, r in pres.items() if self.weights.get(k, 0) > 0)
        return IKResult(q=q, position_residuals=pres, orientation_residuals=ores, iterations=it,
                        success=bool(ok))
