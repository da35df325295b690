"""nao_retarget.lead: the head and arm commands ahead of the IK posture by velocity x lead."""
import numpy as np
import pytest

from nao_retarget import nao_model as nm
from nao_retarget.lead import VelocityLead
from nao_retarget.safety import SafetyFilter

UPPER = np.isin(nm.JOINT_NAMES, nm.UPPER_BODY_JOINTS)


def test_upper_body_is_the_head_and_both_arms():
    assert nm.UPPER_BODY_JOINTS == ["HeadYaw", "HeadPitch",
                                    *[f"{s}{j}" for s in "LR" for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw",
                                                                         "ElbowRoll", "WristYaw")]]


def test_on_a_ramp_the_command_is_where_the_posture_will_be_lead_seconds_later():
    dt, lead = 1 / 30, 0.15
    v = np.linspace(-0.5, 0.5, len(nm.JOINT_NAMES))         # rad/s per joint
    ramp = [0.1 + v * k * dt for k in range(10)]
    f = VelocityLead(lead)
    out = [f(q, dt) for q in ramp]
    assert np.array_equal(out[0], ramp[0])                  # no velocity from one posture
    for k in range(1, 10):
        assert np.allclose(out[k][UPPER], ramp[k][UPPER] + lead * v[UPPER])
        assert np.array_equal(out[k][~UPPER], ramp[k][~UPPER])   # legs: the balance IK's posture


def test_reset_forgets_the_previous_posture_and_zero_is_off():
    f = VelocityLead(0.2)
    f(np.zeros(len(nm.JOINT_NAMES)), 0.05)
    f.reset()
    q = np.full(len(nm.JOINT_NAMES), 0.3)
    assert np.array_equal(f(q, 0.05), q)                    # a jump after a rest is no velocity
    off = VelocityLead(0.0)
    off(np.zeros(len(nm.JOINT_NAMES)), 0.05)
    assert np.array_equal(off(q, 0.05), q)


def test_bad_leads_and_joints_are_refused():
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="lead must be in"):
            VelocityLead(bad)
    with pytest.raises(ValueError, match="unknown joints"):
        VelocityLead(0.1, joints=["LElbowRoll", "Tail"])


def test_the_safety_filter_still_bounds_a_led_command():
    """A lead on a fast motion asks for more than the limits: the filter downstream caps it."""
    dt, f, safety = 1 / 30, VelocityLead(0.5), SafetyFilter(velocity_scale=0.5, acceleration_time=0.1)
    q = safety.rest.copy()
    safety.reset(q)
    t = 0.0
    prev = safety.last.copy()
    for k in range(30):
        target = safety.rest + np.where(UPPER, 1.5 * np.sin(6 * k * dt), 0.0)
        t += dt
        cmd = safety(np.clip(f(target, dt), safety.lower, safety.upper), t)
        assert np.all(np.abs(cmd - prev) <= safety.max_speed * dt + 1e-9)
        assert np.all(cmd >= safety.lower - 1e-12) and np.all(cmd <= safety.upper + 1e-12)
        prev = cmd


def test_the_launch_files_sim_lead_is_nao_retargets():
    """The launch file takes SIM_SERVO_LEAD from nao_retarget.lead, its one source (no copy)."""
    import ast
    from conftest import REPO
    tree = ast.parse((REPO / "interaction_bringup" / "launch" / "pipeline.launch.py").read_text())
    imported = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "nao_retarget.lead"
                and any(a.name == "SIM_SERVO_LEAD" for a in n.names)]
    copies = [n for n in ast.walk(tree) if isinstance(n, ast.Assign)
              and any(getattr(t, "id", None) == "SIM_SERVO_LEAD" for t in n.targets)]
    assert imported and not copies
