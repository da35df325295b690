"""The NAO H25 robot: one source of truth for its kinematics, limits, inertials and geometry.

Every number comes from ``shared/research/nao_facts.md`` (sections in brackets below), which
cites its public sources: Aldebaran's documentation and the BSD-3 ros-naoqi URDF. No mesh or
file of those sources is used: geometry is primitive (boxes, capsules, an ellipsoid) of the
right size, because NAO's meshes are not redistributable (CC BY-NC-ND).

From these tables :func:`urdf` writes the URDF used by Pinocchio (IK) and :func:`mjcf` the MJCF
used by MuJoCo (simulation), so the two can never drift. Aldebaran's joint names and sign
conventions are kept (torso frame X forward, Y left, Z up; zero pose = standing, arms forward).

Choices where the sources disagree [facts section 8]: FootHeight 45.19 mm (V3.3+ doc, not the URDF's
45.11); RHand offset z = -12.31 mm; RKneePitch range from the doc; right-side inertias are the
mirror images of the left ones; V6 head mass 0.65937 kg. The hands' open/close DOF is not
modelled (hands are rigid, part of the wrist link, as in Aldebaran's mass table).
LHipYawPitch and RHipYawPitch are one motor: the URDF marks R as a ``mimic`` of L, the MJCF
couples them with an equality constraint and actuates only L, and the IK solves for L only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import numpy as np

__all__ = ["Joint", "Link", "JOINTS", "LINKS", "FRAMES", "JOINT_NAMES", "ACTUATED_JOINTS",
           "COUPLED", "limits", "urdf", "mjcf", "scene_xml", "total_mass", "zero_pose_com",
           "REST_POSTURE", "STAND_POSTURE", "TORSO_HEIGHT"]

SQ = 0.707106781186548


@dataclass(frozen=True)
class Joint:
    name: str
    parent: str
    child: str
    axis: tuple
    origin: tuple
    lower: float
    upper: float
    velocity: float     # rad/s [facts section 3, S1]
    effort: float       # N m [S1, rough]


@dataclass
class Link:
    name: str
    mass: float
    com: tuple
    inertia: tuple      # ixx iyy izz ixy ixz iyz about the CoM, link axes
    geoms: list = field(default_factory=list)   # (kind, params dict)


def _j(name, parent, child, axis, origin, lo, hi, vel, eff):
    return Joint(name, parent, child, tuple(axis), tuple(origin), lo, hi, vel, eff)


# -- joints [facts section 3; limits = Aldebaran V4/V5 doc ranges] -----------------------------------
def _arm(side):
    s = 1.0 if side == "L" else -1.0
    low = "l" if side == "L" else "r"
    roll = (-0.3142, 1.3265) if side == "L" else (-1.3265, 0.3142)
    elbow = (-1.5446, -0.0349) if side == "L" else (0.0349, 1.5446)
    return [
        _j(f"{side}ShoulderPitch", "torso", f"{side}Shoulder", (0, 1, 0), (0, s * 0.098, 0.100),
           -2.0857, 2.0857, 8.26797, 1.329),
        _j(f"{side}ShoulderRoll", f"{side}Shoulder", f"{side}Bicep", (0, 0, 1), (0, 0, 0),
           *roll, 7.19407, 1.7835),
        _j(f"{side}ElbowYaw", f"{side}Bicep", f"{side}Elbow", (1, 0, 0), (0.105, s * 0.015, 0),
           -2.0857, 2.0857, 8.26797, 1.547),
        _j(f"{side}ElbowRoll", f"{side}Elbow", f"{side}ForeArm", (0, 0, 1), (0, 0, 0),
           *elbow, 7.19407, 1.532),
        _j(f"{side}WristYaw", f"{side}ForeArm", f"{low}_wrist", (1, 0, 0), (0.05595, 0, 0),
           -1.8238, 1.8238, 24.6229, 0.4075),
    ]


def _leg(side):
    s = 1.0 if side == "L" else -1.0
    low = "l" if side == "L" else "r"
    if side == "L":
        roll, knee, apitch, aroll = (-0.379472, 0.790477), (-0.092346, 2.112528), \
            (-1.189516, 0.922747), (-0.39788, 0.769001)
    else:
        roll, knee, apitch, aroll = (-0.790477, 0.379472), (-0.103083, 2.120198), \
            (-1.186448, 0.932056), (-0.768992, 0.397935)
    return [
        _j(f"{side}HipYawPitch", "torso", f"{side}Pelvis", (0, SQ, -s * SQ), (0, s * 0.050, -0.085),
           -1.145303, 0.74081, 4.16174, 3.348),
        _j(f"{side}HipRoll", f"{side}Pelvis", f"{side}Hip", (1, 0, 0), (0, 0, 0), *roll, 4.16174, 3.348),
        _j(f"{side}HipPitch", f"{side}Hip", f"{side}Thigh", (0, 1, 0), (0, 0, 0),
           -1.535889, 0.48409, 6.40239, 3.023),
        _j(f"{side}KneePitch", f"{side}Thigh", f"{side}Tibia", (0, 1, 0), (0, 0, -0.100), *knee, 6.40239, 3.023),
        _j(f"{side}AnklePitch", f"{side}Tibia", f"{side}AnklePitch", (0, 1, 0), (0, 0, -0.1029),
           *apitch, 6.40239, 3.023),
        _j(f"{side}AnkleRoll", f"{side}AnklePitch", f"{low}_ankle", (1, 0, 0), (0, 0, 0), *aroll, 4.16174, 3.348),
    ]


JOINTS = ([_j("HeadYaw", "torso", "Neck", (0, 0, 1), (0, 0, 0.1265), -2.0857, 2.0857, 8.26797, 1.547),
           _j("HeadPitch", "Neck", "Head", (0, 1, 0), (0, 0, 0), -0.672, 0.5149, 7.19407, 1.532)]
          + _arm("L") + _arm("R") + _leg("L") + _leg("R"))
JOINT_NAMES = [j.name for j in JOINTS]
COUPLED = {"RHipYawPitch": "LHipYawPitch"}          # follower -> leader (one motor)
# Head and arms: the joints whose chains hang from the torso alone (no support, no balance).
UPPER_BODY_JOINTS = [n for n in JOINT_NAMES if n.startswith("Head") or n[1:].startswith(("Shoulder", "Elbow", "Wrist"))]
ACTUATED_JOINTS = [n for n in JOINT_NAMES if n not in COUPLED]

# Fixed frames (end effectors, sensors) [facts section 4]: name -> (parent link, xyz).
FRAMES = {
    "l_gripper": ("l_wrist", (0.05775, 0, -0.01231)),
    "r_gripper": ("r_wrist", (0.05775, 0, -0.01231)),
    "l_sole": ("l_ankle", (0, 0, -0.04519)),
    "r_sole": ("r_ankle", (0, 0, -0.04519)),
    "gaze": ("Head", (0.05871, 0, 0.06364)),
    "imu": ("torso", (-0.008, 0.00606, 0.027)),
}

_JOINT_BY_NAME = {j.name: j for j in JOINTS}


def joint_origin(name: str) -> np.ndarray:
    """Origin of joint ``name`` in its parent link's frame (m)."""
    return np.array(_JOINT_BY_NAME[name].origin, dtype=float)


# Derived geometry for retargeting (one source: the joint origins and frames above).
# Roots of the limbs the correspondence scales, in the torso frame (m).
LIMB_ROOTS = {"left_hand": joint_origin("LShoulderPitch"), "right_hand": joint_origin("RShoulderPitch"),
              "left_foot": joint_origin("LHipYawPitch"), "right_foot": joint_origin("RHipYawPitch"),
              "head": joint_origin("HeadYaw")}
UPPER_ARM_LENGTH = float(joint_origin("LElbowYaw")[0])                            # shoulder -> elbow
FOREARM_LENGTH = float(joint_origin("LWristYaw")[0] + FRAMES["l_gripper"][1][0])  # elbow -> gripper
# Limb lengths (m): shoulder -> gripper, hip -> ankle, neck -> gaze [nao_facts section 2, 4].
LIMB_LENGTHS = {"arm": UPPER_ARM_LENGTH + FOREARM_LENGTH,
                "leg": float(-joint_origin("LKneePitch")[2] - joint_origin("LAnklePitch")[2]),
                "head": float(np.hypot(FRAMES["gaze"][1][0], FRAMES["gaze"][1][2]))}
# Torso point above the floor at the zero pose: hip offset + leg + ankle -> sole.
TORSO_HEIGHT = float(-joint_origin("LHipYawPitch")[2] + LIMB_LENGTHS["leg"] - FRAMES["l_sole"][1][2])


# -- inertials [facts section 5, V5; 5b V6 head]: left side, right side mirrored -----------------------
_LEFT = {
    "LShoulder": (0.09304, (-0.00165, -0.02663, 0.00014), (1.83025e-05, 1.39005e-05, 2.01862e-05, 2.06011e-06, 1.88776e-09, -3.66592e-07)),
    "LBicep": (0.15777, (0.02455, 0.00563, 0.0033), (8.7181e-05, 0.000274712, 0.000241812, -2.53381e-05, -1.4213e-05, 4.71439e-07)),
    "LElbow": (0.06483, (-0.02744, 0, -0.00014), (5.59588e-06, 2.66179e-05, 2.76294e-05, 4.21e-09, 2.92241e-07, -1.84e-09)),
    "LForeArm": (0.07761, (0.02556, 0.00281, 0.00076), (2.46746e-05, 3.83837e-05, 3.59708e-05, 3.23152e-06, 1.58221e-06, 1.39194e-07)),
    "l_wrist": (0.18533, (0.03434, -0.00088, 0.00308), (6.86477e-05, 0.000135756, 0.000133228, 1.15465e-07, -2.87254e-06, 2.67539e-06)),
    "LPelvis": (0.06981, (-0.00781, -0.01114, 0.02661), (2.3407e-05, 4.76355e-05, 4.97021e-05, 1.07922e-06, -1.76003e-06, 2.76058e-06)),
    "LHip": (0.14053, (-0.01549, 0.00029, -0.00515), (2.38445e-05, 6.08246e-05, 5.43691e-05, -6.53605e-07, 7.12893e-06, -2.14072e-07)),
    "LThigh": (0.38968, (0.00138, 0.00221, -0.05373), (0.000509844, 0.000465358, 0.000301098, 2.11296e-06, 5.64129e-05, -7.91029e-06)),
    "LTibia": (0.30142, (0.00453, 0.00225, -0.04936), (0.000446171, 0.000388084, 0.000185516, 3.70584e-06, -3.09008e-05, 6.01953e-06)),
    "LAnklePitch": (0.13416, (0.00045, 0.00029, 0.00685), (3.22034e-05, 6.7943e-05, 5.48269e-05, -8.83212e-09, 4.27549e-06, 2.84849e-07)),
    "l_ankle": (0.17184, (0.02542, 0.0033, -0.03239), (8.72911e-05, 0.000353024, 0.000412846, 8.71925e-06, -2.10563e-06, 3.73459e-07)),
}
_CENTRAL = {
    "torso": (1.04956, (-0.00413, 0, 0.04342), (0.00308361, 0.0028835, 0.0015924, 1.43116e-05, -3.30211e-05, -2.70793e-05)),
    "Neck": (0.07842, (-1e-05, 0, -0.02742), (1.60324e-05, 1.70394e-05, 5.53372e-06, 1.57e-09, 3.16276e-09, -5.295e-08)),
}
_HEAD = {
    "V5": (0.60533, (-0.00112, 0, 0.05258), (0.000957766, 0.000816836, 0.000984976, 8.78814e-06, 5.33702e-06, -2.99579e-05)),
    "V6": (0.65937, (0.00109, 0.00146, 0.05719), (7.7181e-4, 6.8121e-4, 7.1471e-4, 4.766e-6, 9.657e-6, -1.8718e-5)),
}


def _mirror_name(name):
    if name.startswith("L"):
        return "R" + name[1:]
    if name.startswith("l_"):
        return "r_" + name[2:]
    return name


def _links(version="V6"):
    table = dict(_CENTRAL)
    table["Head"] = _HEAD[version]
    for name, (m, c, I) in _LEFT.items():
        table[name] = (m, c, I)
        ixx, iyy, izz, ixy, ixz, iyz = I
        table[_mirror_name(name)] = (m, (c[0], -c[1], c[2]), (ixx, iyy, izz, -ixy, ixz, -iyz))
    links = {n: Link(n, m, tuple(c), tuple(I)) for n, (m, c, I) in table.items()}
    # Primitive geometry (kind, dict) in link frames; sizes from the link offsets [facts 2, 4].
    g = lambda n, *geoms: links[n].geoms.extend(geoms)  # noqa: E731
    g("torso", ("box", dict(pos=(-0.008, 0, 0.045), half=(0.045, 0.062, 0.085))))
    g("Neck", ("capsule", dict(a=(0, 0, -0.03), b=(0, 0, 0), r=0.018)))
    g("Head", ("ellipsoid", dict(pos=(0.0, 0, 0.058), half=(0.058, 0.065, 0.062))))
    for s, side in ((1.0, "L"), (-1.0, "R")):
        low = side.lower()
        g(f"{side}Shoulder", ("sphere", dict(pos=(0, 0, 0), r=0.028)))
        g(f"{side}Bicep", ("capsule", dict(a=(0.015, 0, 0), b=(0.095, s * 0.012, 0), r=0.024)))
        g(f"{side}Elbow", ("sphere", dict(pos=(0, 0, 0), r=0.02)))
        g(f"{side}ForeArm", ("capsule", dict(a=(0.01, 0, 0), b=(0.05, 0, 0), r=0.021)))
        g(f"{low}_wrist", ("box", dict(pos=(0.04, 0, -0.006), half=(0.03, 0.018, 0.022))))
        g(f"{side}Pelvis", ("sphere", dict(pos=(0, 0, 0), r=0.02)))
        g(f"{side}Hip", ("sphere", dict(pos=(0, 0, 0), r=0.022)))
        g(f"{side}Thigh", ("capsule", dict(a=(0, 0, -0.01), b=(0, 0, -0.09), r=0.032)))
        g(f"{side}Tibia", ("capsule", dict(a=(0, 0, -0.01), b=(0, 0, -0.093), r=0.03)))
        g(f"{side}AnklePitch", ("sphere", dict(pos=(0, 0, 0), r=0.018)))
        # Foot box from B-Human's outline: front +114 mm, back -48, inner 38, outer 48 [facts 4].
        g(f"{low}_ankle", ("foot", dict(pos=(0.033, s * 0.005, -0.04519 + 0.0155),
                                        half=(0.081, 0.043, 0.0155))))
    return links


LINKS = _links("V6")

# Postures (NAO names, rad): rest = what the robot goes to on tracking loss (arms down, knees
# slightly bent); stand = the simulator's home keyframe.
REST_POSTURE = {"HeadYaw": 0.0, "HeadPitch": 0.0,
                "LShoulderPitch": 1.45, "LShoulderRoll": 0.15, "LElbowYaw": -1.2, "LElbowRoll": -0.5,
                "LWristYaw": 0.0, "RShoulderPitch": 1.45, "RShoulderRoll": -0.15, "RElbowYaw": 1.2,
                "RElbowRoll": 0.5, "RWristYaw": 0.0,
                "LHipYawPitch": 0.0, "LHipRoll": 0.0, "LHipPitch": -0.35, "LKneePitch": 0.7,
                "LAnklePitch": -0.35, "LAnkleRoll": 0.0,
                "RHipYawPitch": 0.0, "RHipRoll": 0.0, "RHipPitch": -0.35, "RKneePitch": 0.7,
                "RAnklePitch": -0.35, "RAnkleRoll": 0.0}
STAND_POSTURE = REST_POSTURE


def limits(names=None):
    """(lower, upper, velocity) arrays for ``names`` (default: all joints)."""
    by = {j.name: j for j in JOINTS}
    names = names or JOINT_NAMES
    return (np.array([by[n].lower for n in names]), np.array([by[n].upper for n in names]),
            np.array([by[n].velocity for n in names]))


def total_mass(links=None) -> float:
    return float(sum(l.mass for l in (links or LINKS).values()))


def zero_pose_com(links=None) -> np.ndarray:
    """Whole-body CoM at the zero pose in the torso frame (every joint frame is parallel to the
    torso frame there, so link origins just add up along the tree)."""
    links = links or LINKS
    origin = {"torso": np.zeros(3)}
    for j in JOINTS:
        origin[j.child] = origin[j.parent] + np.array(j.origin)
    m = sum(l.mass for l in links.values())
    return sum(l.mass * (origin[n] + np.array(l.com)) for n, l in links.items()) / m


# -- writers ----------------------------------------------------------------------------------------
def _f(v):
    return " ".join(f"{x:.9g}" for x in v)


def urdf(version="V6") -> str:
    """The URDF (primitive geometry; RHipYawPitch is a mimic of LHipYawPitch)."""
    links = _links(version)
    out = ['<?xml version="1.0"?>',
           '<!-- Generated by nao_retarget.nao_model from shared/research/nao_facts.md; do not edit. -->',
           '<robot name="nao_h25">']
    for name, link in links.items():
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia
        out.append(f'  <link name="{name}">')
        out.append(f'    <inertial><origin xyz="{_f(link.com)}" rpy="0 0 0"/><mass value="{link.mass:.9g}"/>'
                   f'<inertia ixx="{ixx:.9g}" iyy="{iyy:.9g}" izz="{izz:.9g}" ixy="{ixy:.9g}" '
                   f'ixz="{ixz:.9g}" iyz="{iyz:.9g}"/></inertial>')
        for kind, p in link.geoms:
            geom, origin = _urdf_geom(kind, p)
            for tag in ("visual", "collision"):
                out.append(f'    <{tag}><origin xyz="{_f(origin[0])}" rpy="{_f(origin[1])}"/>'
                           f'<geometry>{geom}</geometry></{tag}>')
        out.append("  </link>")
    for j in JOINTS:
        out.append(f'  <joint name="{j.name}" type="revolute"><parent link="{j.parent}"/>'
                   f'<child link="{j.child}"/><origin xyz="{_f(j.origin)}" rpy="0 0 0"/>'
                   f'<axis xyz="{_f(j.axis)}"/><limit lower="{j.lower:.9g}" upper="{j.upper:.9g}" '
                   f'velocity="{j.velocity:.9g}" effort="{j.effort:.9g}"/>'
                   + (f'<mimic joint="{COUPLED[j.name]}" multiplier="1" offset="0"/>' if j.name in COUPLED else "")
                   + "</joint>")
    for name, (parent, xyz) in FRAMES.items():
        out.append(f'  <link name="{name}"/>')
        out.append(f'  <joint name="{name}_fixed" type="fixed"><parent link="{parent}"/>'
                   f'<child link="{name}"/><origin xyz="{_f(xyz)}" rpy="0 0 0"/></joint>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _urdf_geom(kind, p):
    if kind in ("box", "foot"):
        return f'<box size="{_f(2 * np.array(p["half"]))}"/>', (p["pos"], (0, 0, 0))
    if kind == "sphere":
        return f'<sphere radius="{p["r"]:.9g}"/>', (p["pos"], (0, 0, 0))
    if kind == "ellipsoid":   # URDF has no ellipsoid: the bounding sphere's mean radius
        return f'<sphere radius="{np.mean(p["half"]):.9g}"/>', (p["pos"], (0, 0, 0))
    if kind == "capsule":
        a, b = np.array(p["a"]), np.array(p["b"])
        d = b - a
        L = float(np.linalg.norm(d))
        # URDF cylinders lie along z: rotate z onto d.
        z = d / L
        pitch = float(np.arctan2(np.hypot(z[0], z[1]), z[2]))
        yaw = float(np.arctan2(z[1], z[0]))
        return (f'<cylinder radius="{p["r"]:.9g}" length="{L:.9g}"/>', ((a + b) / 2, (0, pitch, yaw)))
    raise ValueError(kind)


def mjcf(version="V6", floating=True, torso_height=None) -> str:
    """The MJCF (MuJoCo Menagerie conventions: default classes, shell/collision classes, named
    position actuators, hip coupling as an equality, IMU and sole sites, home keyframe).

    ``floating``: a free joint on the torso standing on the floor (include it from scene.xml);
    otherwise the torso is fixed in the world at ``torso_height`` (arm-only experiments)."""
    links = _links(version)
    children = {}
    for j in JOINTS:
        children.setdefault(j.parent, []).append(j)
    frames_by_link = {}
    for name, (parent, xyz) in FRAMES.items():
        frames_by_link.setdefault(parent, []).append((name, xyz))
    h = TORSO_HEIGHT - 0.008 if torso_height is None else torso_height   # knees slightly bent
    lines = [f'<mujoco model="nao_h25_{version.lower()}">',
             '  <!-- Generated by nao_retarget.nao_model from shared/research/nao_facts.md; do not edit. -->',
             '  <compiler angle="radian" autolimits="true"/>',
             '  <option timestep="0.002" integrator="implicitfast"/>',
             '  <default>',
             '    <default class="nao">',
             '      <joint damping="0.4" armature="0.01" frictionloss="0.02"/>',
             '      <position kp="18" dampratio="1" inheritrange="1"/>',
             # Shells (every link but the feet) collide with the floor only (contype 2 against the
             # floor's conaffinity 3), never with each other or the feet: a fall shows as a
             # shell-floor contact and the robot cannot sink through the floor.
             '      <default class="shell"><geom contype="2" conaffinity="0" group="2" condim="3" friction="0.9 0.01 0.001" rgba="0.9 0.9 0.92 1"/></default>',
             '      <default class="collision"><geom contype="1" conaffinity="1" group="3" condim="3" friction="0.9 0.01 0.001" rgba="0.3 0.3 0.35 1"/></default>',
             '      <site group="4" size="0.005"/>',
             '    </default>',
             '  </default>',
             '  <worldbody>']

    def body(link_name, joint, depth):
        ind = "  " * depth
        link = links[link_name]
        pos = "0 0 0" if joint is None else _f(joint.origin)
        if joint is None:
            attrs = f'name="torso" childclass="nao" pos="0 0 {h:.6g}"'
        else:
            attrs = f'name={quoteattr(link_name)} pos="{pos}"'
        lines.append(f"{ind}<body {attrs}>")
        if joint is None and floating:
            lines.append(f'{ind}  <freejoint name="root"/>')
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia
        lines.append(f'{ind}  <inertial pos="{_f(link.com)}" mass="{link.mass:.9g}" '
                     f'fullinertia="{ixx:.9g} {iyy:.9g} {izz:.9g} {ixy:.9g} {ixz:.9g} {iyz:.9g}"/>')
        if joint is not None:
            lines.append(f'{ind}  <joint name="{joint.name}" axis="{_f(joint.axis)}" '
                         f'range="{joint.lower:.9g} {joint.upper:.9g}" actuatorfrcrange="{-joint.effort:.9g} {joint.effort:.9g}"/>')
        for kind, p in link.geoms:
            cls = "collision" if kind == "foot" else "shell"
            lines.append(f"{ind}  " + _mjcf_geom(kind, p, cls, link_name))
        for name, xyz in frames_by_link.get(link_name, []):
            lines.append(f'{ind}  <site name="{name}" pos="{_f(xyz)}"/>')
        for j in children.get(link_name, []):
            body(j.child, j, depth + 1)
        lines.append(f"{ind}</body>")

    body("torso", None, 2)
    lines.append("  </worldbody>")
    lines.append("  <equality>")
    for follower, leader in COUPLED.items():
        lines.append(f'    <joint name="hip_yaw_pitch_coupling" joint1="{follower}" joint2="{leader}" '
                     f'polycoef="0 1 0 0 0"/>')
    lines.append("  </equality>")
    lines.append("  <actuator>")
    for name in ACTUATED_JOINTS:
        j = next(x for x in JOINTS if x.name == name)
        lines.append(f'    <position class="nao" name="{name}" joint="{name}" forcerange="{-j.effort:.9g} {j.effort:.9g}"/>')
    lines.append("  </actuator>")
    lines.append("  <sensor>")
    lines.append('    <gyro name="imu_gyro" site="imu"/>')
    lines.append('    <accelerometer name="imu_accel" site="imu"/>')
    lines.append('    <framequat name="imu_quat" objtype="site" objname="imu"/>')
    lines.append("  </sensor>")
    qpos = []
    if floating:
        qpos += [0.0, 0.0, h, 1.0, 0.0, 0.0, 0.0]
    qpos += [STAND_POSTURE[n] for n in JOINT_NAMES]
    ctrl = [STAND_POSTURE[n] for n in ACTUATED_JOINTS]
    lines.append("  <keyframe>")
    for key in ("home", "stand"):
        lines.append(f'    <key name="{key}" qpos="{_f(qpos)}" ctrl="{_f(ctrl)}"/>')
    lines.append("  </keyframe>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


def _mjcf_geom(kind, p, cls, link):
    if kind in ("box", "foot"):
        return f'<geom class="{cls}" type="box" pos="{_f(p["pos"])}" size="{_f(p["half"])}"/>'
    if kind == "sphere":
        return f'<geom class="{cls}" type="sphere" pos="{_f(p["pos"])}" size="{p["r"]:.9g}"/>'
    if kind == "ellipsoid":
        return f'<geom class="{cls}" type="ellipsoid" pos="{_f(p["pos"])}" size="{_f(p["half"])}"/>'
    if kind == "capsule":
        return (f'<geom class="{cls}" type="capsule" fromto="{_f(p["a"])} {_f(p["b"])}" '
                f'size="{p["r"]:.9g}"/>')
    raise ValueError(kind)


def scene_xml(robot_file="nao.xml") -> str:
    """A scene with floor, light and sky that includes the robot MJCF."""
    return f"""<mujoco model="nao_scene">
  <!-- Generated by nao_retarget.nao_model; do not edit. -->
  <include file="{robot_file}"/>
  <statistic center="0 0 0.3" extent="0.8"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-15" offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1" conaffinity="3"/>
  </worldbody>
</mujoco>
"""
