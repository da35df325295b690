"""NAO's own driver interface (naoqi_driver2): JointAnglesWithSpeed out, the robot's joint_states
and diagnostics in, and the faults at the robot boundary.

The maths alone (nao_retarget.naoqi: speed fraction, message fields, the driver's diagnostics,
setAngles), then the real nodes over DDS with the real message types: retarget and nao_sim,
both with ``interface:=naoqi`` (nao_sim with setAngles semantics stands in for the robot).
naoqi_bridge_msgs comes with the standard tools (``ROS2_TOOLS_SETUP``, sourced by test.sh); the
tests that need it skip with that message where it is absent."""
import os
import subprocess
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter

from conftest import MARTIAL_ARTS, driver_and_executor, publish_time, spin_until
from interaction_learning import skeleton as sk
from nao_retarget import nao_model as nm
from nao_retarget import naoqi as nq
from nao_retarget.safety import SafetyFilter

LOWER, UPPER, VEL = nm.limits()
SCALE = 0.5                   # retarget's default velocity_scale


def _joint_angles_type():
    try:
        return nq.joint_angles_type()
    except RuntimeError:
        pytest.skip("naoqi_bridge_msgs is not installed here: export ROS2_TOOLS_SETUP="
                    "<build>/ros2_tools/install/setup.bash (../shared/ros2_tools/install.sh builds it; "
                    "CI does) before scripts/test.sh")


# -- the maths -----------------------------------------------------------------------------------
def test_speed_fraction_keeps_every_joint_within_the_filters_velocity():
    """Through a random run of the safety filter: 0 < speed <= velocity_scale, and at that one
    speed every joint reaches its command within the period (|dq| <= speed * v_max * dt) while
    none can move faster than velocity_scale * v_max."""
    rng = np.random.default_rng(0)
    f = SafetyFilter(velocity_scale=SCALE)
    prev, t = f.last.copy(), 0.0
    for k in range(300):
        t += rng.uniform(0.02, 0.15)
        target = rng.uniform(LOWER, UPPER) if k % 20 == 0 else prev + rng.normal(0, 0.05, prev.size)
        q = f(target, t)
        mask = rng.random(q.size) > 0.1
        s = nq.speed_fraction(prev, q, f.last_dt, SCALE, mask)
        assert 0 < s <= SCALE
        if f.last_dt > 0:
            assert np.all(np.abs(q - prev)[mask] <= s * VEL[mask] * f.last_dt * (1 + 1e-9) + 1e-12)
        prev = q
    assert nq.speed_fraction(prev, prev, 0.1, SCALE) == nq.MIN_SPEED      # nothing moves
    assert nq.speed_fraction(prev, prev + 1, 0.0, SCALE) == nq.MIN_SPEED   # no time credited
    with pytest.raises(ValueError, match="velocity_scale"):
        nq.speed_fraction(prev, prev, 0.1, 1.5)


def test_joint_angles_fields_are_nao_names_inside_the_urdf_limits_after_float32():
    names, angles, speed, rel = nq.joint_angles_fields(np.r_[UPPER[:12] + 1, LOWER[12:] - 1], 0.3)
    assert names == nm.JOINT_NAMES and rel == 0 and speed == pytest.approx(0.3)
    a = np.array(angles, dtype=np.float32).astype(np.float64)      # what the message carries
    assert np.all(a >= LOWER) and np.all(a <= UPPER)
    mask = np.array([n != "LShoulderPitch" for n in nm.JOINT_NAMES])
    names, angles, _, _ = nq.joint_angles_fields(np.zeros(24), 0.3, mask)
    assert "LShoulderPitch" not in names and len(names) == len(angles) == 23
    with pytest.raises(ValueError, match="speed"):
        nq.joint_angles_fields(np.zeros(24), 0.0)


def _driver_diagnostics(temps=None, stiff=None):
    """A DiagnosticArray as naoqi_driver2 publishes it (src/converters/diagnostics.cpp): one
    status per joint (the hands too), the joints' aggregate, the battery."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    temps, stiff = temps or {}, stiff or {}
    arr = DiagnosticArray()
    for j in nm.JOINT_NAMES + ["LHand", "RHand"]:
        t, s = temps.get(j, 40.0), stiff.get(j, 1.0)
        level, msg = (0, "OK") if t < 68 else (1, "Hot") if t < 74 else (2, "Too hot")
        arr.status.append(DiagnosticStatus(
            level=bytes([level]), name=f"naoqi_driver_joints:{j}", message=msg, hardware_id=j,
            values=[KeyValue(key="Temperature", value=f"{t:g}"), KeyValue(key="Stiffness", value=f"{s:g}"),
                    KeyValue(key="minAngle", value="-2.0857"), KeyValue(key="maxAngle", value="2.0857"),
                    KeyValue(key="maxVelocity", value="8.26797"), KeyValue(key="maxTorque", value="1.3")]))
    arr.status.append(DiagnosticStatus(level=bytes([0]), name="naoqi_driver_joints:Status", message="OK",
                                       hardware_id="joints"))
    arr.status.append(DiagnosticStatus(level=bytes([2]), name="naoqi_driver_battery:Status",
                                       message="Battery almost empty (  20% left)", hardware_id="battery",
                                       values=[KeyValue(key="Percentage", value="20")]))
    return arr


def test_the_drivers_diagnostics_give_hot_and_unstiffened_joints():
    arr = _driver_diagnostics(temps={"LShoulderPitch": 75, "HeadYaw": 69}, stiff={"RElbowRoll": 0.0})
    health = nq.joint_health(arr.status)
    assert set(health) == set(nm.JOINT_NAMES)          # hands, aggregate and battery ignored
    assert health["LShoulderPitch"].temperature == 75 and health["LShoulderPitch"].level == 2
    faults = nq.faulty_joints(health)
    assert set(faults) == {"LShoulderPitch", "HeadYaw", "RElbowRoll"}
    assert "hot" in faults["HeadYaw"] and "stiff" in faults["RElbowRoll"]
    assert nq.faulty_joints(nq.joint_health(_driver_diagnostics().status)) == {}


def test_set_angles_moves_each_joint_at_speed_times_its_limit_and_a_new_command_replaces():
    names = list(nm.ACTUATED_JOINTS)
    sa = nq.SetAngles(names, np.zeros(len(names)))
    i, k = names.index("LShoulderPitch"), names.index("LWristYaw")
    assert sa.command(["LShoulderPitch", "LWristYaw", "RHipYawPitch", "Nope"], [1.0, 1.0, 0.3, 0.0], 0.1) == ["Nope"]
    r = sa.step(0.5)
    assert r[i] == pytest.approx(0.5 * 0.1 * VEL[nm.JOINT_NAMES.index("LShoulderPitch")])
    assert r[k] == pytest.approx(1.0)                   # 2.46 rad/s: there already
    sa.command(["LShoulderPitch"], [-1.0], 0.2)         # replaces target and speed
    r2 = sa.step(0.1)
    assert r2[i] == pytest.approx(r[i] - 0.1 * 0.2 * VEL[nm.JOINT_NAMES.index("LShoulderPitch")])
    assert sa.command(["HeadYaw"], [0.1], 0.0) == ["HeadYaw"]      # speed 0: refused


def test_measured_posture_restarts_after_a_gap_and_measures_the_deviation():
    m = nq.MeasuredPosture(timeout=0.5)
    assert not m.update(["HeadYaw"], [0.1], 0.0)        # incomplete before the first full state
    q = np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES])
    assert m.update(nm.JOINT_NAMES, q, 0.1)             # first complete: start
    assert not m.update(nm.JOINT_NAMES, q, 0.2)
    assert m.fresh(0.6) and not m.fresh(0.8)
    assert m.update(nm.JOINT_NAMES, q, 0.9)             # after the gap: restart
    d, j = m.deviation(q + np.where(np.array(nm.JOINT_NAMES) == "RKneePitch", 0.7, 0.0))
    assert j == "RKneePitch" and d == pytest.approx(0.7)
