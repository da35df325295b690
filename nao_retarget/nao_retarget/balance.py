"""Balance-aware retargeting for a free-standing NAO (Pinocchio, floating base, one QP per iterate).

The fixed-torso IK (:mod:`.ik`) matches the human's extremities in the torso frame. A NAO that
stands on its own feet must also keep them on the floor and keep its centre of mass (CoM) over
the support polygon. :class:`BalanceIK` solves, per frame, a few Gauss-Newton iterates of the
quadratic programme (variables: the 23 independent joints and the 6-D floating base, RHipYawPitch
tied to LHipYawPitch as in :mod:`.ik`)

    min  sum_k w_k |J_k dx - e_k|^2 + lambda |dx|^2
    s.t. J_foot dx = e_foot                    each planted foot: 6-D, world frame (flat, no slip)
         a_i . (c + J_com dx)_xy <= b_i - m    CoM inside the support polygon shrunk by m
         max(lower, q_prev - vel dt) <= q + dx <= min(upper, q_prev + vel dt)   limits, velocity

solved with DAQP (a dense active-set QP solver), warm started from the previous frame. Soft
tasks k: both hands (position) and the head (position, and gaze orientation) at the human's
scaled targets, the torso's height (the pelvis goes down when the human's pelvis goes down, e.g.
kneeling) and its tilt (the human pelvis's, heading removed), and a weak posture term.

Speed (doc/retarget_speed.md). Per frame the QP's shape is laid out once (which Jacobian rows
make which task, weights, bounds, preallocated); an iterate stacks the few frame Jacobians of
one ``computeJointJacobians``, maps them to the QP's variables with one product and assembles H,
f and the constraints with a handful of numpy calls. A frame stops iterating once a step moves
no task by more than ``task_tolerance`` (the state carries over to the next frame, which goes
on from there), and a weak joint's Gauss-Newton step (the wrist yaw's) is damped where it
would overshoot (:meth:`BalanceIK._qp`). ``fast=False`` keeps the previous iteration for
comparison.

Frames. The world is the floor (z up) with NAO starting at the rest posture above its origin,
as the simulator's home keyframe; feet are planted where they stand at :meth:`BalanceIK.reset`.
The human targets of :class:`.correspondence.HumanToNao` are relative to the pelvis (NAO's
torso); here they are placed at the torso's *desired* height and tilt and its *actual*
horizontal position (balance moves the torso sideways, the arms follow it), so the hand error
counts what balance costs the hands (a torso that cannot crouch as deep lifts the hands too).

The paper (IV-D) retargets with IK on the extremities and a fixed robot torso; balance is our
addition. A human's kneel (one knee on the floor) becomes a squat with both feet flat: NAO's
feet stay planted unless the human lifts a foot on purpose (:func:`lifted_foot`, e.g. a kick),
then the CoM is first moved over the stance foot, the foot lifts and follows the human, and is
put back down at its old place before double support resumes.
"""
from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np
import pinocchio as pin

from interaction_learning import skeleton as sk

from . import nao_model as nm
from .correspondence import HUMAN_TO_NAO_AXES

__all__ = ["BalanceIK", "BalanceResult", "SupportPolygon", "sole_corners", "pelvis_rotation",
           "torso_height_target", "lifted_foot", "FOOT_FRAMES", "HAND_FRAMES"]

FOOT_FRAMES = {"left_foot": "l_sole", "right_foot": "r_sole"}
HAND_FRAMES = {"left_hand": "l_gripper", "right_hand": "r_gripper"}
_ANKLE_LINK = {"left_foot": "l_ankle", "right_foot": "r_ankle"}
_SOLE_Z = nm.FRAMES["l_sole"][1][2]            # ankle -> sole (m), negative
_HIP_Z = -0.085                                # torso -> hip line [facts 2]
_LEG = 0.100 + 0.1029                          # thigh + tibia [facts 2]
_HIPS = sk.JOINTS.index("Hips")
_LWA, _LOCAL = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED, pin.ReferenceFrame.LOCAL


def sole_corners(side: str) -> np.ndarray:
    """(4, 2) corners (x, y) of a foot's sole rectangle in its sole frame, from the foot box of
    :mod:`.nao_model` (B-Human's outline)."""
    _, p = next(g for g in nm.LINKS[_ANKLE_LINK[side]].geoms if g[0] == "foot")
    (x, y, _), (hx, hy, _) = p["pos"], p["half"]
    return np.array([[x - hx, y - hy], [x + hx, y - hy], [x + hx, y + hy], [x - hx, y + hy]])


class SupportPolygon:
    """Convex hull of the planted soles' corners (world x, y) as half-planes ``A c <= b``.
    ``margin(c)``: distance from c to the nearest edge, positive inside, negative outside."""

    def __init__(self, points):
        pts = np.unique(np.round(np.asarray(points, dtype=float), 12), axis=0)
        self.vertices = _hull(pts)
        d = np.roll(self.vertices, -1, axis=0) - self.vertices
        n = np.stack([d[:, 1], -d[:, 0]], axis=1)            # outward normals of a CCW hull
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        self.A = n
        self.b = np.einsum("ij,ij->i", n, self.vertices)
        self._inradius = None

    def margin(self, c) -> float:
        c = np.asarray(c, dtype=float)[:2]
        return float(np.min(self.b - self.A @ c))

    def inradius(self) -> float:
        """The largest margin any point has (Chebyshev radius), from below: the best point of a
        41 x 41 grid over the bounding box (within ~2 % of the size for these small polygons;
        an underestimate, so a margin below it is feasible). Computed once."""
        if self._inradius is None:
            lo, hi = self.vertices.min(0), self.vertices.max(0)
            g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 41), np.linspace(lo[1], hi[1], 41)),
                         -1).reshape(-1, 2)
            self._inradius = float(np.max(np.min(self.b[None] - g @ self.A.T, axis=1)))
        return self._inradius


def _cross(u, v):
    return u[0] * v[1] - u[1] * v[0]


def _hull(pts):
    """Andrew's monotone chain, counter-clockwise, no repeated end point."""
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(points):
        out = []
        for p in points:
            while len(out) >= 2 and _cross(out[-1] - out[-2], p - out[-2]) <= 0:
                out.pop()
            out.append(p)
        return out
    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def pelvis_rotation(angles) -> np.ndarray:
    """The human pelvis's orientation in NAO's world axes with its heading removed: the tilt the
    robot's torso should copy (3, 3). ``angles``: 54 canonical angles."""
    R = sk.angles_to_rotations(np.asarray(angles, dtype=np.float64).reshape(1, -1))[0][_HIPS]
    P = HUMAN_TO_NAO_AXES
    Rn = P @ R @ P.T
    yaw = np.arctan2(Rn[1, 0], Rn[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ Rn


def torso_height_target(targets, rotation, standing_height) -> float:
    """NAO's torso height above the floor for the human's posture: NAO's standing height minus
    the human's (scaled) pelvis drop, i.e. how much shorter than a straight leg the longer of the
    two hip-to-ankle verticals is (both from the scaled torso-frame foot targets)."""
    drops = [-(rotation @ targets[k][0])[2] for k in FOOT_FRAMES if k in targets]
    if not drops:
        return standing_height
    full = -_HIP_Z + _LEG
    return standing_height - max(0.0, full - max(drops))


def lifted_foot(targets, rotation, lift_height=0.025, straight=0.85):
    """The foot the human lifts on purpose (e.g. a kick), or None: one ankle is at least
    ``lift_height`` (m, NAO scale) above the other while the stance leg is nearly straight
    (vertical hip-to-ankle at least ``straight`` x the leg). A kneel (stance leg bent, pelvis
    low) therefore keeps both feet down."""
    if not all(k in targets for k in FOOT_FRAMES):
        return None
    z = {k: (rotation @ targets[k][0])[2] for k in FOOT_FRAMES}
    low, high = sorted(FOOT_FRAMES, key=lambda k: z[k])
    if z[high] - z[low] < lift_height:
        return None
    if -z[low] + _HIP_Z < straight * _LEG:
        return None
    return high


@dataclass
class BalanceResult:
    q: np.ndarray                 # (24,) joint angles, nao_model.JOINT_NAMES order
    base: np.ndarray              # (7,) torso placement in the world: xyz + quaternion (x, y, z, w)
    com: np.ndarray               # (3,) world
    support_margin: float         # m, CoM to the nearest edge of the support polygon (> 0 inside)
    hand_errors: dict             # hand -> m, world-frame distance to its placed target
    position_residuals: dict      # every target -> m (hands, head; swing foot)
    foot_errors: dict             # planted foot -> (position m, orientation rad) from its plant
    support: tuple                # planted feet
    torso_height: float           # m, achieved; the target is ``torso_height_target``
    torso_height_target: float
    iterations: int
    success: bool                 # every QP solved with the constraints met


class BalanceIK:
    """Floating-base IK keeping NAO balanced (see the module docstring).

    ``com_margin`` [m]: how far inside the support polygon the CoM stays (capped 5 mm short of
    the polygon's inradius, so a single foot stays feasible); ``weights``: task weights (keys
    ``hand``, ``head``, ``head_orientation``, ``torso_height``, ``torso_tilt``, ``torso_xy``,
    ``swing_foot``, ``posture``, ``com_shift``); ``damping`` lambda; ``max_iterations`` QPs per
    frame (fewer when a step moves no variable by more than ``tolerance`` [rad or m], or, with
    ``fast``, no task -- hand, head, torso, swing foot -- by more than ``task_tolerance`` [m or
    rad]: the wrist yaws and other weakly determined joints may still creep, their effect on the
    tasks is below it); ``fast`` also damps the Gauss-Newton overshoot of weak joints (see
    :meth:`_qp`); ``fast=False`` is the iteration as it was before (step norm only, for
    comparison: ``ik_bench --compare``); ``velocity_scale``: the
    fraction of NAO's joint velocity limits a frame may use (as the safety filter);
    ``com_shift_speed`` [m/s]: how fast the weight moves onto the stance foot before a lift;
    ``torso_speed`` [m/s]: the fastest the torso-height target moves (crouching, standing up);
    ``allow_foot_lift``: a foot may lift when the human lifts one on purpose. The settings are
    read at construction (the QP layouts are cached): a change means a new ``BalanceIK``, as
    the retarget node does."""

    DEFAULT_WEIGHTS = {"hand": 1.0, "head": 0.2, "head_orientation": 0.05, "torso_height": 10.0,
                       "torso_tilt": 2.0, "torso_xy": 0.5, "swing_foot": 1.0, "posture": 2e-3,
                       "com_shift": 50.0}

    def __init__(self, com_margin=0.02, weights=None, damping=1e-4, max_iterations=5,
                 velocity_scale=0.5, allow_foot_lift=True, lift_height=0.025, limit_margin=0.01,
                 tolerance=2e-3, com_shift_speed=0.15, torso_speed=0.15, fast=True,
                 task_tolerance=5e-4):
        if not (0 <= com_margin < 0.1 and np.isfinite(com_margin)):
            raise ValueError(f"com_margin must be in [0, 0.1) m, got {com_margin!r}")
        if not (task_tolerance >= 0 and np.isfinite(task_tolerance)):
            raise ValueError(f"task_tolerance must be >= 0 (m or rad), got {task_tolerance!r}")
        if not 0 < velocity_scale <= 1:
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale!r}")
        self.weights = dict(self.DEFAULT_WEIGHTS)
        for k, v in (weights or {}).items():
            if k not in self.DEFAULT_WEIGHTS or not (v >= 0 and np.isfinite(v)):
                raise ValueError(f"bad balance weight {k}={v!r} (known: {list(self.DEFAULT_WEIGHTS)})")
            self.weights[k] = float(v)
        self.com_margin, self.damping = float(com_margin), float(damping)
        self.max_iterations, self.velocity_scale = int(max_iterations), float(velocity_scale)
        self.tolerance, self.com_shift_speed = float(tolerance), float(com_shift_speed)
        self.fast, self.task_tolerance = bool(fast), float(task_tolerance)
        self._dt = 0.1
        self.torso_speed = float(torso_speed)
        self.allow_foot_lift, self.lift_height = bool(allow_foot_lift), float(lift_height)
        self.model = pin.buildModelFromXML(nm.urdf(), pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        model = self.model
        self.q_index = np.array([model.joints[model.getJointId(n)].idx_q for n in nm.JOINT_NAMES])
        v_index = np.array([model.joints[model.getJointId(n)].idx_v for n in nm.JOINT_NAMES])
        self.variables = list(nm.ACTUATED_JOINTS)
        nj = len(self.variables)
        self.n = nj + 6
        S = np.zeros((model.nv, self.n))            # Pinocchio velocity <- [joints, base]
        for i, name in enumerate(nm.JOINT_NAMES):
            S[v_index[i], self.variables.index(nm.COUPLED.get(name, name))] = 1.0
        S[:6, nj:] = np.eye(6)
        self.S = S
        self._var_q = np.array([self.q_index[nm.JOINT_NAMES.index(n)] for n in self.variables])
        self._full_of_var = np.array([self.variables.index(nm.COUPLED.get(n, n)) for n in nm.JOINT_NAMES])
        lo, hi, vel = nm.limits(self.variables)
        # Limits shrunk like the safety filter's, so it never has to clamp what this solves.
        self.lower, self.upper = lo + limit_margin, hi - limit_margin
        self.velocity = vel * self.velocity_scale
        self.fid = {k: model.getFrameId(f) for k, f in {**FOOT_FRAMES, **HAND_FRAMES, "head": "gaze"}.items()}
        self.rest = np.array([nm.REST_POSTURE[n] for n in self.variables])
        self._legs = np.array([i for i, n in enumerate(self.variables) if any(
            p in n for p in ("Hip", "Knee", "Ankle"))])
        # The posture term (legs only) and the damping are diagonal in the QP's Hessian.
        self._post_w = np.zeros(self.n)
        self._post_w[self._legs] = self.weights["posture"]
        self._diag = self.damping + self._post_w
        self._layouts = {}             # QP layouts by shape (see _layout)
        self.reset()

    # -- state --------------------------------------------------------------------------------
    def reset(self, q=None):
        """Stand at joint angles ``q`` (24,; default the rest posture) with the torso upright
        over the world origin and both soles flat on the floor; plant both feet there."""
        qj = np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES]) if q is None else np.asarray(q, float)
        qp = pin.neutral(self.model)
        qp[self.q_index] = qj
        pin.framesForwardKinematics(self.model, self.data, qp)
        soles = [self.data.oMf[self.fid[k]].translation for k in FOOT_FRAMES]
        qp[2] = -min(s[2] for s in soles)
        self.qp = qp
        pin.framesForwardKinematics(self.model, self.data, qp)
        self.planted = {k: self.data.oMf[self.fid[k]].copy() for k in FOOT_FRAMES}
        self.home = {k: M.copy() for k, M in self.planted.items()}
        self.standing_height = float(qp[2])
        self.phase, self.swing = "double", None
        self._h_prev = None
        self._update_polygon()
        return self

    def _update_polygon(self):
        pts = [ (M.rotation[:2, :2] @ sole_corners(k).T).T + M.translation[:2] for k, M in self.planted.items()]
        self.polygon = SupportPolygon(np.vstack(pts))
        self._centre = np.mean([M.translation[:2] for M in self.planted.values()], axis=0)
        self._margin = self._feasible_margin(self.polygon)

    def _feasible_margin(self, polygon) -> float:
        """The CoM margin used on ``polygon``: ``com_margin``, but at least 5 mm short of the
        polygon's inradius (a single foot is narrower than a large margin)."""
        return max(0.0, min(self.com_margin, polygon.inradius() - 0.005))

    @property
    def joints(self) -> np.ndarray:
        return self.qp[self.q_index].copy()

    def com(self, qp=None) -> np.ndarray:
        return pin.centerOfMass(self.model, self.data, self.qp if qp is None else qp).copy()

    def placements(self, qp=None) -> dict:
        """World placements (pos, R) of the feet, hands, head and torso for a full Pinocchio q."""
        qp = self.qp if qp is None else qp
        pin.framesForwardKinematics(self.model, self.data, qp)
        out = {k: (self.data.oMf[f].translation.copy(), self.data.oMf[f].rotation.copy())
               for k, f in self.fid.items()}
        out["torso"] = (self.data.oMi[1].translation.copy(), self.data.oMi[1].rotation.copy())
        return out

    # -- solve ----------------------------------------------------------------------------------
    def step(self, targets: dict, dt: float, rotation=None) -> BalanceResult:
        """One frame. ``targets``: :meth:`HumanToNao.targets` (torso frame); ``dt`` [s] since
        the previous frame (velocity limits); ``rotation``: the human pelvis tilt
        (:func:`pelvis_rotation`), default upright."""
        R_des = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        dt = float(dt) if dt > 0 and np.isfinite(dt) else 0.1
        self._dt = dt
        h_des = float(np.clip(torso_height_target(targets, R_des, self.standing_height),
                              0.15, self.standing_height + 0.01))
        # The torso goes down and up no faster than torso_speed: dropping fast unloads the feet
        # (they slide) and stopping fast loads them with more than the weight.
        if self._h_prev is not None:
            h_des = float(np.clip(h_des, self._h_prev - self.torso_speed * dt, self._h_prev + self.torso_speed * dt))
        self._h_prev = h_des
        self._phase_update(targets, R_des)
        v_prev = self.qp[self._var_q]
        lo = np.maximum(self.lower, v_prev - self.velocity * dt)
        hi = np.minimum(self.upper, v_prev + self.velocity * dt)
        ok = True
        it = 0
        L = self._layout(targets, R_des, h_des)
        # A few more iterates if the planted feet are still off (the equalities are linearised:
        # a large step, e.g. the weight shift before a kick, leaves millimetres).
        for it in range(1, self.max_iterations + 4):
            dx, solved = self._qp(L, lo, hi)
            ok = ok and solved
            self.qp = pin.integrate(self.model, self.qp, self.S @ dx)
            if self._plant_error < 1e-4 and (np.abs(dx).max() < self.tolerance or it >= self.max_iterations
                                             or (self.fast and np.abs(self._Jt @ dx).max() < self.task_tolerance)):
                break
        return self._result(L, it, ok)

    def _phase_update(self, targets, R):
        """Double support unless the human lifts a foot on purpose (see the module docstring)."""
        if not self.allow_foot_lift:
            return
        lifted = lifted_foot(targets, R, self.lift_height)
        if self.phase == "double" and lifted is not None:
            self.phase, self.swing = "shift", lifted
            stance = [k for k in FOOT_FRAMES if k != lifted]
            M = self.planted[stance[0]]
            self._stance_polygon = SupportPolygon((M.rotation[:2, :2] @ sole_corners(stance[0]).T).T
                                                  + M.translation[:2])
        elif self.phase == "shift":
            if lifted != self.swing:
                self.phase, self.swing = "double", None
            elif self._stance_polygon.margin(self.com()) >= self._feasible_margin(self._stance_polygon) - 1e-3:
                self.phase = "single"
                del self.planted[self.swing]
                self.polygon, self._margin = self._stance_polygon, self._feasible_margin(self._stance_polygon)
        elif self.phase == "single" and lifted != self.swing:
            self.phase = "land"
        elif self.phase == "land":
            pl = self.placements()[self.swing]
            home = self.home[self.swing]
            if np.linalg.norm(pl[0] - home.translation) < 0.004 and \
                    np.linalg.norm(pin.log3(pl[1].T @ home.rotation)) < 0.05:
                self.planted[self.swing] = home.copy()
                self.phase, self.swing = "double", None
                self._update_polygon()

    def _layout(self, targets, R_des, h_des):
        """The QP's shape for one frame (constant over its iterates): which Jacobian rows make
        the tasks and constraints, their weights and preallocated bounds (cached per shape:
        targets present, phase, planted feet, polygon size), plus this frame's desired offsets."""
        keys = tuple(k for k in ("left_hand", "right_hand", "head") if k in targets)
        head_rot = "head" in targets and targets["head"][1] is not None and self.weights["head_orientation"] > 0
        swing = self.swing if self.phase in ("single", "land") and self.swing is not None else None
        shape = (keys, head_rot, self.phase, swing, tuple(self.planted), len(self.polygon.b))
        L = self._layouts.get(shape)
        if L is None:
            if len(self._layouts) > 64:
                self._layouts.clear()
            L = self._layouts[shape] = self._new_layout(keys, head_rot, swing)
        L["pos_des"] = np.array([R_des @ targets[k][0] for k in keys], dtype=float).reshape(-1, 3)
        L["head_rot"] = (self.fid["head"], R_des @ targets["head"][1]) if head_rot else None
        L["R_des"], L["h_des"] = R_des, h_des
        # Swing-foot goal (single support: the human's foot, placed like the hands).
        if swing is not None and self.phase == "single" and swing in targets:
            L["swing_goal"] = R_des @ (targets[swing][0] + np.array([0, 0, _SOLE_Z]))
        else:
            L["swing_goal"] = None
        return L

    def _new_layout(self, keys, head_rot, swing):
        """Jacobian stack (Pinocchio velocity columns, times ``S`` once per iterate): 6 rows per
        position target (hands, head; world-aligned), the torso's 6 (world-aligned), the CoM's
        3, 6 per planted foot (local), and the swing foot's 6 (local) and 6 (world-aligned)."""
        w = self.weights
        L = {}
        L["frames"] = [(self.fid[k], _LWA) for k in keys]
        o_t = 6 * len(keys)
        o_c = o_t + 6
        o_f = o_c + 3
        L["frames"] += [(self.fid[k], _LOCAL) for k in self.planted]
        o_s = o_f + 6 * len(self.planted)
        if swing is not None:
            L["frames"] += [(self.fid[swing], _LOCAL), (self.fid[swing], _LWA)]
        L["swing"] = swing
        L["o_t"], L["o_c"] = o_t, o_c
        # Task rows, in the order of the error vector (see _qp).
        rows, sub, weights = [], [], []
        for i, k in enumerate(keys):
            rows += [6 * i, 6 * i + 1, 6 * i + 2]
            sub += [len(rows) - 3, len(rows) - 2]          # the target moves with the torso
            weights += [w["head" if k == "head" else "hand"]] * 3
        L["pos_fids"], L["pos_keys"] = [self.fid[k] for k in keys], keys
        if head_rot:
            j = 6 * keys.index("head")
            rows += [j + 3, j + 4, j + 5]
            weights += [w["head_orientation"]] * 3
        rows += [o_t + 2, o_t, o_t + 1, o_t + 3, o_t + 4, o_t + 5]       # height, xy, tilt
        weights += [w["torso_height"]] + [w["torso_xy"]] * 2 + [w["torso_tilt"]] * 3
        if swing is not None:
            rows += list(range(o_s, o_s + 6))
            weights += [w["swing_foot"] * (1.0 if self.phase == "single" else 20.0)] * 6
        if self.phase == "shift":
            rows += [o_c, o_c + 1]
            weights += [w["com_shift"]] * 2
        L["rows"], L["weights"] = np.array(rows), np.array(weights)
        L["w_pos"] = 0.5 * L["weights"][:3 * len(keys):3]
        L["sub"] = np.array(sub, dtype=int)
        L["sub_src"] = np.tile([o_t, o_t + 1], len(keys))
        L["e"] = np.empty(len(rows))
        # Constraints: joint bounds (simple), planted feet (equalities), CoM in the shrunk
        # polygon (inequalities), the swing sole above the floor.
        nj, nf, nb = len(self.variables), 6 * len(self.planted), len(self.polygon.b)
        m = nf + nb + (1 if swing is not None else 0)
        L["A_rows"] = np.array([o_f + i for i in range(nf)], dtype=int)
        L["A"] = np.empty((m, self.n))
        L["bu"], L["bl"] = np.empty(nj + m), np.empty(nj + m)
        L["bl"][nj + nf:nj + nf + nb] = -1e30
        if swing is not None:
            L["bu"][-1] = 1e30
        sn = np.zeros(nj + m, dtype=np.int32)
        sn[nj:nj + nf] = 5
        L["sense"] = sn
        L["o_sz"] = o_s + 6 + 2 if swing is not None else None      # swing, world z row
        L["n_task"], L["nf"], L["nb"] = len(rows), nf, nb
        return L

    def _qp(self, L, lo, hi):
        """One Gauss-Newton iterate: the QP of the module docstring at the current ``qp``;
        returns (dx, solved). Assembled with a handful of numpy calls on the layout ``L``."""
        model, data, qp = self.model, self.data, self.qp
        pin.computeJointJacobians(model, data, qp)
        pin.updateFramePlacements(model, data)
        c = pin.centerOfMass(model, data, qp)
        Jstack = [pin.getFrameJacobian(model, data, f, rf) for f, rf in L["frames"]]
        Jstack.insert(len(L["pos_fids"]), pin.jacobianCenterOfMass(model, data, qp, False))
        Jstack.insert(len(L["pos_fids"]), pin.getJointJacobian(model, data, 1, _LWA))
        JS = np.concatenate(Jstack) @ self.S
        Jt = JS[L["rows"]]
        Jt[L["sub"]] -= JS[L["sub_src"]]
        self._Jt = Jt
        # Errors, in the order of the task rows.
        Mt = data.oMi[1]
        p_t, R_t = Mt.translation, Mt.rotation
        R_des, h_des = L["R_des"], L["h_des"]
        origin = np.array([p_t[0], p_t[1], h_des])
        e = L["e"]
        npos = 3 * len(L["pos_fids"])
        if npos:
            e[:npos] = (origin + L["pos_des"] - np.array([data.oMf[f].translation for f in L["pos_fids"]])).ravel()
        i = npos
        if L["head_rot"] is not None:
            fid, R_goal = L["head_rot"]
            e[i:i + 3] = pin.log3(R_goal @ data.oMf[fid].rotation.T)
            i += 3
        e[i] = h_des - p_t[2]
        e[i + 1:i + 3] = self._centre - p_t[:2]             # weakly over the feet
        e[i + 3:i + 6] = pin.log3(R_des @ R_t.T)
        i += 6
        swing = L["swing"]
        if swing is not None:
            M = data.oMf[self.fid[swing]]
            if L["swing_goal"] is not None:
                # The human's foot, never below the floor, sole flat; up first, then out.
                goal = origin + L["swing_goal"]
                goal[2] = max(goal[2], 0.01)
                home = self.home[swing].translation
                goal[:2] = home[:2] + (goal[:2] - home[:2]) * min(max(M.translation[2] / 0.02, 0.0), 1.0)
                goal = pin.SE3(self.home[swing].rotation, goal)
            else:
                goal = self.home[swing]      # landing is the priority once the human's foot is down
            e[i:i + 6] = pin.log6(M.actInv(goal)).vector
            i += 6
        if self.phase == "shift":
            # Bring the CoM over the stance foot before lifting (a strong soft task), gradually.
            step = self._stance_polygon.vertices.mean(0) - c[:2]
            n = np.linalg.norm(step)
            if n > self.com_shift_speed * self._dt:
                step *= self.com_shift_speed * self._dt / n
            e[i:i + 2] = step
        JW = Jt.T * L["weights"]
        H = JW @ Jt
        H.flat[::self.n + 1] += self._diag
        if self.fast and npos:
            # Gauss-Newton drops the residual's curvature: for a point at distance r from a
            # joint's axis the true Hessian has up to w |e| r more on that joint's diagonal
            # than Gauss-Newton's w r^2 (r: the norm of the joint's Jacobian column). Where
            # |e| > r (a target out of reach and a short lever: the wrist yaw turns the gripper
            # on a 1.2 cm circle, the elbow yaw of a straight arm hardly more) the step
            # overshoots more than twice over and the iterates swing between the velocity
            # bounds instead of converging. Half the deficit, w r (|e| - r) / 2, restores
            # convergence; it damps the step only: the fixed point (the QP's step zero) is the
            # same.
            nj = len(self.variables)
            Jp = Jt[:npos, :nj]
            r = np.sqrt((Jp * Jp).reshape(-1, 3, nj).sum(1))
            err = e[:npos].reshape(-1, 3)
            err = np.sqrt((err * err).sum(1))
            H.flat[:nj * (self.n + 1):self.n + 1] += L["w_pos"] @ (r * np.maximum(err[:, None] - r, 0.0))
        v = qp[self._var_q]
        # The weak posture term on the legs only (their redundancy: knee forward, hips back; on
        # the arms it would pull the hands off their targets) is diagonal: added to H and f.
        nj, nf, nb = len(self.variables), L["nf"], L["nb"]
        f = -(JW @ e)
        f[:nj] += self._post_w[:nj] * (v - self.rest)
        # Constraints.
        A, bu, bl = L["A"], L["bu"], L["bl"]
        A[:nf] = JS[L["A_rows"]]
        Pg = self.polygon
        A[nf:nf + nb] = Pg.A @ JS[L["o_c"]:L["o_c"] + 2]
        bu[:nj] = hi - v
        bl[:nj] = lo - v
        for j, (k, M_goal) in enumerate(self.planted.items()):
            bu[nj + 6 * j:nj + 6 * j + 6] = pin.log6(data.oMf[self.fid[k]].actInv(M_goal)).vector
        bl[nj:nj + nf] = bu[nj:nj + nf]
        self._plant_error = float(np.abs(bu[nj:nj + nf]).max()) if nf else 0.0
        bu[nj + nf:nj + nf + nb] = Pg.b - self._margin - Pg.A @ c[:2]
        if swing is not None:
            A[-1] = JS[L["o_sz"]]
            bl[-1] = -data.oMf[self.fid[swing]].translation[2]
        sn = L["sense"]
        x, _, flag, info = daqp.solve(H, f, A, bu, bl, sn)
        self.last_qp_iterations = info["iterations"]
        if flag == 1:
            return np.asarray(x), True
        # Infeasible (e.g. the CoM was pushed out by a phase change): the CoM bounds become soft.
        sn = sn.copy()
        sn[nj + nf:nj + nf + nb] = 8
        x, _, flag, _ = daqp.solve(H, f, A, bu, bl, sn)
        if flag == 1:
            return np.asarray(x), False
        return np.zeros(self.n), False

    def _result(self, L, it, ok):
        model, data, qp = self.model, self.data, self.qp
        c = pin.centerOfMass(model, data, qp).copy()       # also the joint placements
        pin.updateFramePlacements(model, data)
        p_t = data.oMi[1].translation
        h_des = L["h_des"]
        res = {}
        if L["pos_fids"]:
            origin = np.array([p_t[0], p_t[1], h_des])
            d = origin + L["pos_des"] - np.array([data.oMf[f].translation for f in L["pos_fids"]])
            res = dict(zip(L["pos_keys"], np.sqrt(np.einsum("ij,ij->i", d, d)).tolist()))
        feet = {}
        for k, M in self.planted.items():
            Mf = data.oMf[self.fid[k]]
            feet[k] = (float(np.linalg.norm(Mf.translation - M.translation)),
                       float(np.linalg.norm(pin.log3(Mf.rotation.T @ M.rotation))))
        Pg = self.polygon
        return BalanceResult(q=qp[self.q_index], base=qp[:7].copy(), com=c,
                             support_margin=float((Pg.b - Pg.A @ c[:2]).min()),
                             hand_errors={k: res[k] for k in HAND_FRAMES if k in res},
                             position_residuals=res, foot_errors=feet, support=tuple(self.planted),
                             torso_height=float(p_t[2]), torso_height_target=h_des,
                             iterations=it, success=bool(ok))
