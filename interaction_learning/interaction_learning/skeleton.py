"""The canonical human joint set of the interaction models, and the mappings onto it.

18 joints x 3 angles = 54 values per agent (the paper's 18 joints, 3 angles each):

    Hips (root orientation), Spine, Neck, Head,
    LeftShoulder (clavicle), LeftArm (upper arm), LeftForeArm, LeftHand, and the same Right...,
    LeftUpLeg (thigh), LeftLeg (shin), LeftFoot, and the same Right...

Each joint's three angles are its rotation relative to its canonical parent (the Hips: relative
to the world), as intrinsic Euler angles in radians, named ``"<Joint>.<axis>"`` in rotation
order. All joints but the root use Z-Y-X, R = Rz(z) Ry(y) Rx(x) (the BVH channel order
``Zrotation Yrotation Xrotation``): for limbs hanging down in the zero pose the middle axis is
the twist about the bone, so the gimbal singularity (y = +-90 deg) lies outside the human range.
The root uses Y-X-Z, R = Ry(y) Rx(x) Rz(z): heading about the vertical first, so a person
turning round never meets the singularity (which is at 90 deg pitch, lying down). Over time
each angle is unwrapped so it never jumps by 2 pi.
Body frame (BVH convention): Y up, the person faces +Z, +X is the person's left.

Mapping tables (one place, used everywhere):

* ``CMU_BVH``: canonical joint -> the BVH joint whose global orientation defines it. A
  canonical joint's rotation is the relative rotation between that BVH joint and the BVH joint
  of its canonical parent, so intermediate joints (CMU's LowerBack, Spine, Neck, LHipJoint...)
  are folded in.
* ``KINECT_V2`` / ``KINECT_V1``: canonical joint -> Kinect joint name, following the Kinect SDK
  convention that a joint's orientation is that of the bone ending at it (ElbowLeft = the left
  upper arm). Kinect-style ``sensor_msgs/JointState`` streams name their values
  ``"<KinectJoint>.<axis>"``, e.g. ``"ElbowLeft.z"``.
"""
from __future__ import annotations

import numpy as np

from .bvh import BVH, BVHJoint

__all__ = ["JOINTS", "PARENTS", "SIDES", "ANGLE_NAMES", "CMU_BVH", "KINECT_V2", "KINECT_V1", "K4ABT_JOINTS",
           "NUISI_TO_K4ABT",
           "kinect_angle_names", "canonical_angles_from_bvh", "continuous_angles", "rotations_to_angles", "EULER_ORDER", "canonical_bvh", "angles_to_rotations",
           "default_offsets", "forward_kinematics", "mapping_for_names"]

SIDES = ("Left", "Right")
# The kinematic tree, written once as chains that each start at a joint already in it: the
# trunk, then the arms (from the spine) and the legs (from the hips), left before right.
_CHAINS = (("Hips", "Spine", "Neck", "Head"),
           *(("Spine", f"{s}Shoulder", f"{s}Arm", f"{s}ForeArm", f"{s}Hand") for s in SIDES),
           *(("Hips", f"{s}UpLeg", f"{s}Leg", f"{s}Foot") for s in SIDES))
JOINTS = ("Hips",) + tuple(j for chain in _CHAINS for j in chain[1:])
PARENTS = {"Hips": None, **{j: parent for chain in _CHAINS for parent, j in zip(chain, chain[1:])}}
EULER_ORDER = {j: ("YXZ" if PARENTS[j] is None else "ZYX") for j in JOINTS}
ANGLE_NAMES = tuple(f"{j}.{a.lower()}" for j in JOINTS for a in EULER_ORDER[j])
PARENT_INDEX = np.array([-1 if PARENTS[j] is None else JOINTS.index(PARENTS[j]) for j in JOINTS])

# CMU's BVH skeleton names the canonical joints as we do, but for the spine and neck segments.
CMU_BVH = {**{j: j for j in JOINTS}, "Spine": "Spine1", "Neck": "Neck1"}
# Kinect v2 names the trunk joints its own way and a limb joint "<Joint><Side>" after the joint
# at the end of its bone (LeftArm, the upper arm, is ElbowLeft).
_KINECT_LIMB_JOINTS = {"Shoulder": "Shoulder", "Arm": "Elbow", "ForeArm": "Wrist", "Hand": "Hand",
                       "UpLeg": "Knee", "Leg": "Ankle", "Foot": "Foot"}
KINECT_V2 = {"Hips": "SpineBase", "Spine": "SpineMid", "Neck": "Neck", "Head": "Head",
             **{f"{s}{limb}": f"{kinect}{s}" for s in SIDES for limb, kinect in _KINECT_LIMB_JOINTS.items()}}
# Kinect v1 names the limbs as v2 does; only the trunk joints differ.
KINECT_V1 = {**KINECT_V2, "Hips": "HipCenter", "Spine": "Spine", "Neck": "ShoulderCenter"}
MAPPINGS = {"canonical": {j: j for j in JOINTS}, "cmu": CMU_BVH, "kinect_v2": KINECT_V2,
            "kinect_v1": KINECT_V1}

# Azure Kinect Body Tracking SDK joints (k4abt_joint_id_t), in SDK index order: a marker of the
# Azure Kinect ROS driver on /body_tracking_data has id = body_id * 100 + this index. These are
# 3-D position skeletons (interaction_learning.features), not the canonical angle set.
K4ABT_JOINTS = ("PELVIS", "SPINE_NAVEL", "SPINE_CHEST", "NECK",
                "CLAVICLE_LEFT", "SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT",
                "HANDTIP_LEFT", "THUMB_LEFT",
                "CLAVICLE_RIGHT", "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT",
                "HANDTIP_RIGHT", "THUMB_RIGHT",
                "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT",
                "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT",
                "HEAD", "NOSE", "EYE_LEFT", "EAR_LEFT", "EYE_RIGHT", "EAR_RIGHT")
# NuiSI's (Nuitrack's) 10 joints -> k4abt names, to import a recording under k4abt names.
NUISI_TO_K4ABT = {"head": "HEAD", "neck": "NECK", "torso": "SPINE_CHEST", "waist": "PELVIS",
                  "left_shoulder": "SHOULDER_LEFT", "left_elbow": "ELBOW_LEFT",
                  "left_hand": "HAND_LEFT", "right_shoulder": "SHOULDER_RIGHT",
                  "right_elbow": "ELBOW_RIGHT", "right_hand": "HAND_RIGHT"}

# End effectors of the canonical skeleton: joint -> bone it ends (for FK and retargeting).
END_SITES = {"Head": np.array([0.0, 18.0, 2.0]), "LeftHand": np.array([0.0, -8.0, 0.0]),
             "RightHand": np.array([0.0, -8.0, 0.0]), "LeftFoot": np.array([0.0, -4.0, 14.0]),
             "RightFoot": np.array([0.0, -4.0, 14.0])}


def kinect_angle_names(version: int = 2):
    """Kinect-style JointState names for the canonical angles, in canonical order."""
    table = KINECT_V2 if version == 2 else KINECT_V1
    return [f"{table[j]}.{a.lower()}" for j in JOINTS for a in EULER_ORDER[j]]


def mapping_for_names(names) -> np.ndarray:
    """Index array so that ``values[idx]`` are the canonical angles, for a list of
    JointState names in any supported convention (canonical, Kinect v2 or v1); raises
    ValueError naming missing or unknown joints."""
    names = list(names)
    pos = {n: i for i, n in enumerate(names)}
    best = None
    for label, table in MAPPINGS.items():
        wanted = [f"{table[j]}.{a.lower()}" for j in JOINTS for a in EULER_ORDER[j]]
        missing = [w for w in wanted if w not in pos]
        if not missing:
            return np.array([pos[w] for w in wanted])
        if best is None or len(missing) < len(best[1]):
            best = (label, missing)
    label, missing = best
    raise ValueError(f"joint names match no supported skeleton; closest is {label} which misses "
                     f"{len(missing)} of 54 angles (first: {missing[:4]})")


def rotations_to_angles(R: np.ndarray) -> np.ndarray:
    """(T, 18, 3, 3) local rotations -> (T, 54) canonical Euler angles (not unwrapped)."""
    T = R.shape[0]
    out = np.empty((T, len(JOINTS), 3))
    for order in set(EULER_ORDER.values()):
        idx = [i for i, j in enumerate(JOINTS) if EULER_ORDER[j] == order]
        from scipy.spatial.transform import Rotation   # here: 1 s of import a node start need not pay
        e = Rotation.from_matrix(R[:, idx].reshape(-1, 3, 3)).as_euler(order)
        out[:, idx] = e.reshape(T, len(idx), 3)
    return out.reshape(T, -1)


def _euler_entries():
    """Flat positions in a (18 joints, 3 channels, 3, 3) array of each channel's elementary
    rotation entries: 1 at (i, i), cos at (j, j) and (k, k), -sin at (j, k), sin at (k, j), with
    i the channel's axis and (i, j, k) cyclic."""
    i = np.array([["XYZ".index(c) for c in EULER_ORDER[jn]] for jn in JOINTS]).ravel()
    j, k = (i + 1) % 3, (i + 2) % 3
    base = 9 * np.arange(len(i))
    return tuple(base + 3 * r + c for r, c in ((i, i), (j, j), (k, k), (j, k), (k, j)))


_EULER_ENTRIES = _euler_entries()


def angles_to_rotations(angles: np.ndarray) -> np.ndarray:
    """(T, 54) canonical angles -> (T, 18, 3, 3) local rotations: intrinsic Euler rotations in
    each joint's EULER_ORDER (scipy's upper-case convention), R = E0 E1 E2 of the channels'
    elementary rotations, in numpy (the same matrices as scipy's Rotation.from_euler, to
    rounding, at a fraction of its per-call cost: one frame per message)."""
    a = np.asarray(angles, dtype=np.float64).reshape(-1, 3 * len(JOINTS))
    c, s = np.cos(a), np.sin(a)
    E = np.zeros((a.shape[0], 27 * len(JOINTS)))
    one, jj, kk, jk, kj = _EULER_ENTRIES
    E[:, one] = 1.0
    E[:, jj] = c
    E[:, kk] = c
    E[:, jk] = -s
    E[:, kj] = s
    E = E.reshape(-1, len(JOINTS), 3, 3, 3)
    return E[:, :, 0] @ E[:, :, 1] @ E[:, :, 2]


def canonical_angles_from_bvh(bvh: BVH, mapping: dict | None = None) -> np.ndarray:
    """(frames, 54) canonical angles (radians, unwrapped) of a BVH recording.

    ``mapping``: canonical joint -> BVH joint; by default the canonical names themselves if the
    file has them all, else CMU's (``CMU_BVH``)."""
    if mapping is None:
        names = set(bvh.names)
        mapping = MAPPINGS["canonical"] if set(JOINTS) <= names else CMU_BVH
    missing = [f"{j} (BVH joint {mapping[j]!r})" for j in JOINTS if mapping[j] not in bvh.names]
    if missing:
        raise ValueError(f"{bvh.source}: the BVH file lacks joints of the canonical set: {missing[:4]}")
    _, R = bvh.forward_kinematics()
    idx = np.array([bvh.index(mapping[j]) for j in JOINTS])
    G = R[:, idx]                                                  # global orientations
    local = G.copy()
    for j, p in enumerate(PARENT_INDEX):
        if p >= 0:
            local[:, j] = np.swapaxes(G[:, p], 1, 2) @ G[:, j]
    return continuous_angles(rotations_to_angles(local))


BRANCH_START = -0.75 * np.pi


def continuous_angles(angles: np.ndarray) -> np.ndarray:
    """Unwrap (T, D) angles over time, then shift each column by a multiple of 2 pi so its
    first frame lies in [-3/4 pi, 5/4 pi). The fixed branch makes separate recordings agree
    (a person facing -Z has heading +pi in every trial, never -pi in some), and it puts the
    branch cut away from the common headings 0, +-pi/2 and pi."""
    a = np.unwrap(np.asarray(angles, dtype=np.float64), axis=0)
    first = a[:1]
    shift = np.floor((first - BRANCH_START) / (2 * np.pi)) * 2 * np.pi
    return a - shift


def default_offsets(height_cm: float = 175.0) -> dict:
    """Adult skeleton offsets {joint: offset from the canonical parent} in cm, zero pose standing
    with the arms hanging down; scaled by height (175 cm nominal)."""
    s = height_cm / 175.0
    off = {"Hips": [0.0, 95.0, 0.0], "Spine": [0.0, 25.0, 0.0], "Neck": [0.0, 27.0, 0.0],
           "Head": [0.0, 8.0, 0.0],
           "LeftShoulder": [3.0, 22.0, 0.0], "LeftArm": [15.0, 0.0, 0.0],
           "LeftForeArm": [0.0, -29.0, 0.0], "LeftHand": [0.0, -25.0, 0.0],
           "RightShoulder": [-3.0, 22.0, 0.0], "RightArm": [-15.0, 0.0, 0.0],
           "RightForeArm": [0.0, -29.0, 0.0], "RightHand": [0.0, -25.0, 0.0],
           "LeftUpLeg": [9.0, -3.0, 0.0], "LeftLeg": [0.0, -44.0, 0.0], "LeftFoot": [0.0, -43.0, 0.0],
           "RightUpLeg": [-9.0, -3.0, 0.0], "RightLeg": [0.0, -44.0, 0.0],
           "RightFoot": [0.0, -43.0, 0.0]}
    return {k: np.array(v) * s for k, v in off.items()}


def offsets_from_bvh(bvh: BVH, mapping: dict) -> dict:
    """Canonical offsets of a BVH skeleton at its zero pose: each canonical joint's position
    relative to its canonical parent's (intermediate joints folded in)."""
    zero = BVH(joints=bvh.joints, frame_time=bvh.frame_time,
               motion=np.zeros((1, bvh.motion.shape[1])), source=bvh.source)
    p, _ = zero.forward_kinematics()
    out = {}
    for j in JOINTS:
        pj = p[0, bvh.index(mapping[j])]
        out[j] = pj if PARENTS[j] is None else pj - p[0, bvh.index(mapping[PARENTS[j]])]
    return out


# END_SITES are for the nominal skeleton, whose spine segment is this long (cm); other
# skeletons scale them by their spine length (end_site_scale).
NOMINAL_SPINE_CM = 25.0


def end_site_scale(offsets: dict) -> float:
    """Factor from the nominal skeleton's end sites (and head points) to ``offsets``' size."""
    return float(np.linalg.norm(np.asarray(offsets["Spine"], dtype=float)) / NOMINAL_SPINE_CM)


def _tree_levels():
    """The canonical joints by depth in the tree (the root alone first) and their parents."""
    depth = np.zeros(len(JOINTS), dtype=int)
    for j, par in enumerate(PARENT_INDEX):      # parents come before their children
        depth[j] = 0 if par < 0 else depth[par] + 1
    levels = [np.flatnonzero(depth == d) for d in range(depth.max() + 1)]
    return levels, [PARENT_INDEX[lv] for lv in levels]


_TREE_LEVELS, _TREE_LEVEL_PARENTS = _tree_levels()


def global_pose(angles: np.ndarray, offsets: dict | None = None, root_positions=None):
    """The one human forward kinematics: (T, 54) angles -> global joint positions (T, 18, 3)
    and rotations (T, 18, 3, 3) along the canonical tree; the root at ``root_positions`` (T, 3)
    or at its offset."""
    offsets = offsets or default_offsets()
    R_loc = angles_to_rotations(angles)
    T = R_loc.shape[0]
    off = np.stack([offsets[j] for j in JOINTS])
    R = np.empty_like(R_loc)
    p = np.empty((T, len(JOINTS), 3))
    root = _TREE_LEVELS[0]
    R[:, root] = R_loc[:, root]
    p[:, root] = off[root] if root_positions is None else np.asarray(root_positions).reshape(-1, 1, 3)
    for idx, par in zip(_TREE_LEVELS[1:], _TREE_LEVEL_PARENTS[1:]):     # one level at a time
        Rp = R[:, par]
        R[:, idx] = Rp @ R_loc[:, idx]
        p[:, idx] = p[:, par] + (Rp @ off[idx][..., None])[..., 0]
    return p, R


def forward_kinematics(angles: np.ndarray, offsets: dict | None = None, root_positions=None):
    """Canonical FK: (T, 54) angles -> global joint positions (T, 18, 3) and end sites
    {Head, LeftHand, RightHand, LeftFoot, RightFoot: (T, 3)}, in the offsets' unit (cm)."""
    offsets = offsets or default_offsets()
    p, R = global_pose(angles, offsets, root_positions)
    ends = {}
    scale = end_site_scale(offsets)
    for name, site in END_SITES.items():
        j = JOINTS.index(name)
        ends[name] = p[:, j] + R[:, j] @ (site * scale)
    return p, ends


def canonical_bvh(angles: np.ndarray, rate: float, offsets: dict | None = None,
                  root_positions: np.ndarray | None = None) -> BVH:
    """A BVH of the canonical skeleton (cm, ZYX channels) playing ``angles`` (T, 54) radians."""
    offsets = offsets or default_offsets()
    angles = np.asarray(angles, dtype=np.float64)
    T = angles.shape[0]
    if root_positions is None:
        root_positions = np.broadcast_to(offsets["Hips"], (T, 3))
    joints = []
    for j in JOINTS:
        par = PARENTS[j]
        chans = [f"{a}rotation" for a in EULER_ORDER[j]]
        if par is None:
            chans = ["Xposition", "Yposition", "Zposition"] + chans
        end = END_SITES.get(j)
        joints.append(BVHJoint(name=j, parent=-1 if par is None else JOINTS.index(par),
                               offset=np.zeros(3) if par is None else np.array(offsets[j], float),
                               channels=chans,
                               end_site=None if end is None else end * end_site_scale(offsets)))
    start = 0
    for jt in joints:
        jt.channel_start = start
        start += len(jt.channels)
    deg = np.degrees(angles.reshape(T, len(JOINTS), 3))
    cols = [np.asarray(root_positions, dtype=np.float64)]
    for j in range(len(JOINTS)):
        cols.append(deg[:, j])
    return BVH(joints=joints, frame_time=1.0 / rate, motion=np.concatenate(cols, axis=1))
