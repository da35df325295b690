"""Retargeting from predicted positions: a response in position features (each joint's x, y, z
in the controlled person's body frame, metres; ``interaction_learning.features``) becomes NAO IK
targets directly, with no forward kinematics of an angle vector.

The body frame (x forward, y left, z up) has NAO's torso axes, so a limb's end-point offset
from its root joint is used as it is, scaled segment-wise as :class:`correspondence.HumanToNao`
scales it: hand - shoulder by NAO's arm length over the human's (upper arm + forearm, measured
on the first response), ankle (or foot) - hip by the leg ratio, added to NAO's limb roots
(``nao_model.LIMB_ROOTS``). Joints are found by name in the usual spellings (left_hand,
HAND_LEFT, LHand, LeftHand, ...; :func:`interaction_learning.features.side_joint`). Departure:
the angle path expresses targets in the human's pelvis frame of each frame; here the body frame
is fixed at the first frame, so a person who turns during the interaction turns the targets.
Joints without a counterpart (an upper-body skeleton has no feet) give no target: the IK keeps
those limbs where they are, and the head has no target (positions carry no gaze direction).
"""
from __future__ import annotations

import numpy as np

from interaction_learning.features import side_joint
from interaction_learning.skeleton import SIDES

from . import nao_model as nm

__all__ = ["PositionsToNao", "joint_names_of_values"]


def joint_names_of_values(value_names) -> list | None:
    """The joint names of position-feature value names ``"<joint>.x|y|z"`` (in order), or None
    when the names are not position features."""
    names = list(value_names)
    if not names or len(names) % 3:
        return None
    joints = [n[:-2] for n in names[0::3]]
    for k, j in enumerate(joints):
        if names[3 * k: 3 * k + 3] != [f"{j}.x", f"{j}.y", f"{j}.z"]:
            return None
    return joints


def _pick(names, parts, side):
    for part in parts:
        i = side_joint(names, part, side)
        if i is not None:
            return i
    return None


class PositionsToNao:
    """NAO IK targets from position features of the joints ``joint_names``; ``scales``: optional
    {arm, leg} overrides of the automatic ratios."""

    def __init__(self, joint_names, scales=None):
        self.joint_names = list(joint_names)
        n = self.joint_names
        self.limbs = {}
        for side in (s.lower() for s in SIDES):
            sh, el = _pick(n, ("shoulder", "arm"), side), _pick(n, ("elbow", "forearm", "farm"), side)
            ha = _pick(n, ("hand", "wrist"), side)
            if sh is not None and ha is not None:
                self.limbs[f"{side}_hand"] = ("arm", sh, el, ha)
            hip, kn = _pick(n, ("hip", "upleg"), side), _pick(n, ("knee", "leg"), side)
            an = _pick(n, ("ankle", "foot"), side)
            if hip is not None and an is not None:
                self.limbs[f"{side}_foot"] = ("leg", hip, kn, an)
        if not any(k.endswith("hand") for k in self.limbs):
            raise ValueError(f"position response has no shoulder and hand joints to retarget "
                             f"(joints: {n[:6]}...)")
        self.fixed_scales = {k: float(v) for k, v in (scales or {}).items() if v}
        for k, v in self.fixed_scales.items():
            if k not in ("arm", "leg") or not (v > 0 and np.isfinite(v)):
                raise ValueError(f"bad scale {k}={v!r}")
        self.scales = dict(self.fixed_scales)

    def _length(self, P, root, mid, end):
        if mid is None:
            return float(np.linalg.norm(P[end] - P[root]))
        return float(np.linalg.norm(P[mid] - P[root]) + np.linalg.norm(P[end] - P[mid]))

    def targets(self, values) -> dict:
        """Position features (J*3,) -> {target: (position (3,) in NAO's torso frame, None)}."""
        P = np.asarray(values, dtype=np.float64).reshape(len(self.joint_names), 3)
        for kind in ("arm", "leg"):
            if kind not in self.scales:
                lengths = [self._length(P, r, m, e) for k, (kd, r, m, e) in self.limbs.items()
                           if kd == kind]
                if lengths and max(lengths) > 1e-3:
                    self.scales[kind] = nm.LIMB_LENGTHS[kind] / max(lengths)
        out = {}
        for target, (kind, root, _, end) in self.limbs.items():
            if kind in self.scales:
                out[target] = (nm.LIMB_ROOTS[target] + self.scales[kind] * (P[end] - P[root]), None)
        return out

    def reset(self) -> None:
        """Measure the human's limb lengths again on the next response."""
        self.scales = dict(self.fixed_scales)
