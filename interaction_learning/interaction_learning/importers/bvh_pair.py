"""A pair of BVH recordings of two interacting people (one capture volume and clock, e.g. the
CMU pairs) as a trial with both people's joint positions -- forward kinematics of the files'
own skeletons (:meth:`bvh.BVH.forward_kinematics`) -- and their canonical joint angles.

Positions are the 18 canonical joints (:data:`skeleton.JOINTS`, mapped as
:func:`skeleton.canonical_angles_from_bvh` maps them), in metres, turned from BVH's Y-up frame
into z up by the proper rotation (x, y, z) -> (z, x, y). BVH has no length unit: ``length_unit``
(metres per file unit) defaults to a guess from the skeleton's height in its zero pose (m, cm,
or CMU's scaled unit of 0.0564 m = 1/0.45 inch).
"""
from __future__ import annotations

import os

import numpy as np

from ..contract import MODEL_RATE_HZ
from . import RecordingError, PairRecording, resample_frames
from .. import skeleton as sk
from ..bvh import BVH, read_bvh

__all__ = ["CMU_UNIT_M", "guess_length_unit", "load_pair"]

CMU_UNIT_M = 2.54 / 0.45 / 100.0   # CMU's scaled BVH unit, metres
_Y_UP_TO_Z_UP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def guess_length_unit(bvh: BVH) -> float:
    """Metres per unit from the zero-pose height of the skeleton (an adult is 1.4-2.1 m)."""
    zero = BVH(joints=bvh.joints, frame_time=bvh.frame_time,
               motion=np.zeros((1, bvh.motion.shape[1])), source=bvh.source)
    p, _ = zero.forward_kinematics()
    height = float(np.ptp(p[0, :, 1]))
    for unit in (1.0, 0.01, CMU_UNIT_M, 0.0254):
        if 1.2 <= height * unit <= 2.3:
            return unit
    raise RecordingError(f"{bvh.source}: cannot tell the length unit (zero-pose height "
                         f"{height:.3g} units); give length_unit (--length-unit)")


def _mapping(bvh):
    return sk.MAPPINGS["canonical"] if set(sk.JOINTS) <= set(bvh.names) else sk.CMU_BVH


def load_pair(partner_bvh, controlled_bvh, behavior: str, rate: float = MODEL_RATE_HZ,
              group: str | None = None, skip_frames: int = 0, length_unit: float | None = None):
    """The two files as one trial (a list of one) at ``rate`` Hz over their common time span;
    ``PairRecording.source["angles"]`` holds both people's canonical angles (T, 54) on the same grid."""
    recs = []
    for path in (partner_bvh, controlled_bvh):
        bvh = read_bvh(path)
        if bvh.n_frames <= skip_frames + 1:
            raise RecordingError(f"{path}: {bvh.n_frames} frames, nothing left after skipping "
                                 f"{skip_frames}")
        table = _mapping(bvh)
        unit = length_unit or guess_length_unit(bvh)
        p, _ = bvh.forward_kinematics()
        idx = [bvh.index(table[j]) for j in sk.JOINTS]
        pos = (p[:, idx] * unit) @ _Y_UP_TO_Z_UP.T
        angles = sk.canonical_angles_from_bvh(bvh, table)
        t = np.arange(bvh.n_frames) * bvh.frame_time
        recs.append((t[skip_frames:], pos[skip_frames:], angles[skip_frames:], unit))
    start = max(recs[0][0][0], recs[1][0][0])
    stop = min(recs[0][0][-1], recs[1][0][-1])
    grid = start + np.arange(int(np.floor((stop - start) * rate + 1e-9)) + 1) / rate
    if len(grid) < 2:
        raise RecordingError(f"{partner_bvh} and {controlled_bvh} overlap for under 2 frames")
    P = resample_frames(recs[0][1], recs[0][0], grid)
    C = resample_frames(recs[1][1], recs[1][0], grid)
    ang = [resample_frames(r[2], r[0], grid) for r in recs]
    name = group or os.path.splitext(os.path.basename(os.fspath(partner_bvh)))[0]
    return [PairRecording(partner=P, controlled=C, partner_joints=sk.JOINTS, controlled_joints=sk.JOINTS,
                  behavior=behavior, group=name, active=(0, len(grid)), times=grid,
                  rate=float(rate), shared_frame=True,
                  source={"format": "bvh", "files": {"partner": os.path.abspath(partner_bvh),
                                                      "controlled": os.path.abspath(controlled_bvh)},
                          "length_unit_m": [recs[0][3], recs[1][3]], "skip_frames": skip_frames,
                          "angles": {"partner": ang[0], "controlled": ang[1]}})]
