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

from conftest import INSTALL, MARTIAL_ARTS, driver_and_executor, publish_time, spin_until
from ros_helpers import started_with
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
    assert nq.speed_groups(prev, prev, 0.1, SCALE) == [(pytest.approx(np.ones(24, bool)), nq.MIN_SPEED)]
    assert nq.speed_fraction(prev, prev + 1, 0.0, SCALE) == nq.MIN_SPEED   # no time credited
    with pytest.raises(ValueError, match="velocity_scale"):
        nq.speed_fraction(prev, prev, 0.1, 1.5)


def test_speed_groups_give_each_joint_a_speed_close_to_what_it_needs():
    """The joints of a command in at most 4 messages: every joint sent once, each reaches its
    target within dt at its group's speed, none faster than velocity_scale; inside a group (not
    the last) the fastest needs at most twice the slowest's fraction."""
    rng = np.random.default_rng(1)
    f = SafetyFilter(velocity_scale=SCALE)
    prev, t = f.last.copy(), 0.0
    for k in range(200):
        t += 0.1
        q = f(prev + rng.normal(0, 0.2, prev.size), t)
        mask = rng.random(q.size) > 0.2
        groups = nq.speed_groups(prev, q, f.last_dt, SCALE, mask)
        assert 1 <= len(groups) <= 4
        cover = np.sum([g for g, _ in groups], axis=0)
        np.testing.assert_array_equal(cover, mask.astype(int))
        if f.last_dt == 0:                 # the first call is credited no time: no motion
            prev = q
            continue
        need = np.abs(q - prev) / (f.last_dt * VEL)
        for j, (g, s) in enumerate(groups):
            assert 0 < s <= SCALE and np.all(need[g] <= s * (1 + 1e-9) + 1e-12)
            if j < len(groups) - 1:
                assert np.all(np.maximum(need[g], nq.MIN_SPEED) >= s / 2 - 1e-12)
        prev = q


def test_speed_groups_let_a_lagging_robot_catch_up_within_the_filters_bound():
    """With the robot's measured posture, a joint's speed also closes the distance from where
    the robot is to the target within dt (a lag is not kept for ever), and never exceeds
    velocity_scale; a robot on its target needs no more than the command's own speed."""
    dt = 1.0 / 30.0
    prev = np.zeros(VEL.size)
    q = prev.copy()
    q[0] = 0.05 * SCALE * VEL[0] * dt           # the command moves joint 0 at 5 % of the bound
    on_target = dict((np.flatnonzero(g)[0], s) for g, s in nq.speed_groups(prev, q, dt, SCALE, measured=prev)
                     if g[0])
    behind = prev.copy()
    behind[0] = -0.5 * SCALE * VEL[0] * dt     # the robot lags 0.5 dt of the bound behind
    far = prev.copy()
    far[0] = -10.0                            # far behind: capped at the bound
    speed = {name: next(s for g, s in nq.speed_groups(prev, q, dt, SCALE, measured=m) if g[0])
             for name, m in (("on", prev), ("behind", behind), ("far", far))}
    assert on_target and speed["on"] == pytest.approx(0.05 * SCALE)
    assert speed["behind"] == pytest.approx(0.55 * SCALE)
    assert speed["far"] == pytest.approx(SCALE)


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
    # Somewhere on the way the recent commands went: following with a delay, not off.
    way = q + np.linspace(-0.3, 0.6, 5)[:, None]
    assert m.deviation(way)[0] == 0.0
    assert m.deviation(way + 1.0)[0] == pytest.approx(0.7)


# -- the nodes over DDS ----------------------------------------------------------------------------
def _responses(n=30, trial="kick_left_low_03"):
    from interaction_learning.bagio import read_demonstration_bag
    from interaction_msgs.msg import InteractionResponse
    _, A, _ = read_demonstration_bag(MARTIAL_ARTS / trial).aligned(10.0)
    return [InteractionResponse(algorithm="pm_im", behavior="kick_left_low", joint_names=list(sk.ANGLE_NAMES),
                                positions=a.tolist()) for a in A[:n]]


class Rig:
    """retarget and nao_sim with interface:=naoqi on one executor, and the test's probe:
    every /joint_angles message (with its DDS source time) and /joint_states kept."""

    def __init__(self, ros_context, retarget_params=(), sim=True):
        from nao_retarget.nodes.retarget import RetargetNode
        from nao_sim_bridge.nodes.nao_sim import NaoSimNode
        self.JA = _joint_angles_type()
        self.retarget = RetargetNode(context=ros_context, parameter_overrides=[
            Parameter("interface", value="naoqi"), Parameter("balance", value=False),
            Parameter("timeout", value=0.5), *retarget_params])
        self.sim = NaoSimNode(context=ros_context, parameter_overrides=[
            Parameter("interface", value="naoqi"), Parameter("floating", value=False),
            Parameter("publish_tf", value=False)]) if sim else None
        self.ctx = ros_context

    def __enter__(self):
        from interaction_msgs.msg import InteractionResponse
        from sensor_msgs.msg import JointState
        nodes = [self.retarget] + ([self.sim] if self.sim else [])
        self._cm = driver_and_executor(self.ctx, *nodes, name="naoqi_probe")
        self.probe, self.ex = self._cm.__enter__()
        self.cmds, self.sent, self.states = [], [], []

        def on_cmd(m, info):
            self.sent.append(publish_time(info))
            self.cmds.append(m)
        self.probe.create_subscription(self.JA, "/joint_angles", on_cmd, 1000)
        self.probe.create_subscription(JointState, "/joint_states",
                                       lambda m, i: self.states.append((publish_time(i), m)), 1000)
        self.pub = self.probe.create_publisher(InteractionResponse, "/interaction/response", 10)
        assert spin_until(self.ex, lambda: self.pub.get_subscription_count() > 0
                          and self.probe.count_subscribers("/joint_angles") >= 2 - (self.sim is None))
        if self.sim is not None:
            assert spin_until(self.ex, lambda: len(self.states) > 0, 10.0)
        return self

    def __exit__(self, *exc):
        return self._cm.__exit__(*exc)

    def play(self, responses, rate=10.0):
        t0 = time.monotonic()
        for k, m in enumerate(responses):
            spin_until(self.ex, lambda: time.monotonic() >= t0 + k / rate, 1.0, step=0.005)
            m.header.stamp.sec, m.header.stamp.nanosec = 100 + k // 10, (k % 10) * 100_000_000
            self.pub.publish(m)

    def measured(self):
        m = self.states[-1][1]
        d = dict(zip(m.name, m.position))
        return np.array([d[n] for n in nm.JOINT_NAMES])


def _cycles(cmds, sent):
    """[(time, {joint: angle})]: the messages of one command (a few, the joints grouped by
    speed, all with the command's stamp) put together."""
    out, last = [], None
    for m, t in zip(cmds, sent):
        stamp = (m.header.stamp.sec, m.header.stamp.nanosec)
        if stamp != last:
            out.append((t, {}))
            last = stamp
        out[-1][1].update(zip(m.joint_names, m.joint_angles))
    return out


def _vector(angles):
    return np.array([angles[n] for n in nm.JOINT_NAMES])


def _check_messages(cmds, sent, states=(), scale=SCALE, slack=0.05):
    """Every JointAnglesWithSpeed valid (NAO names, URDF limits, 0 < speed <= scale, absolute:
    under setAngles no joint moves faster than scale x its limit), and every command of a joint
    within NAO's velocity limit over the time since the previous command of that joint, or
    since the robot's last measured state (``states``: [(source time, JointState)]; a restart
    from the measured posture, e.g. after a reconnect, is no motion of the robot). Times are DDS
    source timestamps, + ``slack`` s for the jitter between a node's clock reading and its
    publish on a loaded machine; retarget runs at scale = 0.5 of the limits, as in test_safety."""
    st_t = np.array([t for t, _ in states])
    st_q = [dict(zip(m.name, m.position)) for _, m in states]
    last = {}
    for k, (m, t) in enumerate(zip(cmds, sent)):
        names = list(m.joint_names)
        assert len(names) == len(m.joint_angles) and set(names) <= set(nm.JOINT_NAMES) and len(set(names)) == len(names)
        assert 0 < m.speed <= scale + 1e-6 and m.relative == 0
        idx = [nm.JOINT_NAMES.index(n) for n in names]
        a = np.array(m.joint_angles, dtype=np.float64)
        assert np.all(a >= LOWER[idx]) and np.all(a <= UPPER[idx]), names
        j = int(np.searchsorted(st_t, t)) - 1 if len(st_t) else -1
        for n, i, v in zip(names, idx, a):
            if i in last:
                t0, v0 = last[i]
                ok = abs(v - v0) <= VEL[i] * (t - t0 + slack) + 1e-5
                if not ok and j >= 0:
                    ok = abs(v - st_q[j][n]) <= VEL[i] * (t - st_t[j] + slack) + 1e-5
                near = [] if ok else [(round(t - st_t[i], 3), round(st_q[i].get(n, np.nan), 3))
                                      for i in range(max(j - 4, 0), j + 1)]
                assert ok, (f"{n} moved {v - v0:.3f} rad in {t - t0:.3f} s (message {k} of {len(cmds)}, "
                            f"t = {t:.3f}, from {v0:.3f} to {v:.3f}), and is not where the robot was "
                            f"either (the last measured states before it, (s before, rad): {near})")
            last[i] = (t, v)


@pytest.mark.slow
def test_naoqi_replay_every_joint_angles_message_is_valid_and_starts_from_the_measured_posture(ros_context):
    """A 3 s replay through retarget -> nao_sim, both interface:=naoqi: no command before the
    robot's first joint_states, the first one at the measured posture (the simulator's home
    keyframe, not retarget's rest), every message valid, the robot following its commands."""
    # A long timeout: retarget does not take the robot to rest before the first response.
    with Rig(ros_context, [Parameter("timeout", value=30.0)]) as rig:
        # Another controller (or a hand) puts the arms forward before retarget runs.
        rig.ex.remove_node(rig.retarget)
        other = rig.probe.create_publisher(rig.JA, "/joint_angles", 10)
        arms = rig.JA(joint_names=["LShoulderPitch", "RShoulderPitch"], joint_angles=[0.2, 0.3], speed=0.3)
        spin_until(rig.ex, lambda: rig.sim.commands > 0 or other.publish(arms), 3.0, step=0.1)
        assert spin_until(rig.ex, lambda: abs(rig.measured()[nm.JOINT_NAMES.index("RShoulderPitch")] - 0.3) < 0.05, 5.0)
        spin_until(rig.ex, lambda: False, 0.3)
        rig.probe.destroy_publisher(other)
        home = rig.measured()
        del rig.cmds[:], rig.sent[:]             # the other controller's messages
        rig.ex.add_node(rig.retarget)
        assert spin_until(rig.ex, lambda: rig.retarget.measured.q is not None, 10.0)
        rig.play(_responses(30))
        spin_until(rig.ex, lambda: False, 0.5)
        cycles = _cycles(rig.cmds, rig.sent)
        assert len(cycles) >= 28, len(cycles)
        assert all(len(c) == 24 for _, c in cycles)          # every joint, in up to 4 messages
        assert len(rig.cmds) <= 4 * len(cycles)
        _check_messages(rig.cmds, rig.sent, rig.states)
        first = _vector(cycles[0][1])
        assert np.abs(first - home).max() < 0.05, np.abs(first - home).max()
        assert np.abs(np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES]) - home).max() > 1.0
        # The robot follows: head and arms within 0.05 rad of the last command (0.5 s to settle;
        # the fixed-torso simulator's hanging legs sag under gravity, in either interface).
        q_cmd = _vector(cycles[-1][1])
        assert np.abs(rig.measured() - q_cmd)[:12].max() < 0.05
        moved = max(np.abs(_vector(c) - first).max() for _, c in cycles)
        assert moved > 0.3, moved
        assert rig.sim.rejected == 0


def test_naoqi_joint_states_stop_then_commands_stop_and_resume_from_the_measured_posture(ros_context):
    with Rig(ros_context, [Parameter("state_timeout", value=0.3)]) as rig:
        assert spin_until(rig.ex, lambda: rig.retarget.measured.q is not None, 10.0)
        rig.play(_responses(10))
        # The robot's driver goes silent (the simulator stops: its node leaves the executor).
        rig.ex.remove_node(rig.sim)
        t_stop = time.monotonic()
        rig.play(_responses(20)[10:])
        late = [t for t in rig.sent if t > time.time() - (time.monotonic() - t_stop) + 0.3 + 0.15]
        assert not late, f"{len(late)} commands more than state_timeout after the last joint_states"
        n = len(rig.cmds)
        # The driver is back (reconnect): commands start again from the measured posture.
        rig.ex.add_node(rig.sim)
        rig.play(_responses(30)[20:])
        spin_until(rig.ex, lambda: False, 0.3)
        assert len(rig.cmds) > n + 5 and rig.retarget.resyncs >= 2
        # From the last command before the silence, or from where the robot was measured: the
        # first command after the reconnect is within the velocity limit of the measurement.
        _check_messages(rig.cmds[n - 1:], rig.sent[n - 1:], rig.states)
        t_back = rig.sent[n]
        t_meas, before = [(t, m) for t, m in rig.states if t < t_back][-1]
        d = dict(zip(before.name, before.position))
        q0 = np.array([d[j] for j in nm.JOINT_NAMES])
        q_back = _vector(_cycles(rig.cmds[n:], rig.sent[n:])[0][1])
        assert np.all(np.abs(q_back - q0) <= VEL * (t_back - t_meas + 0.05))


def test_naoqi_a_hot_or_unstiffened_joint_is_no_longer_commanded(ros_context):
    from diagnostic_msgs.msg import DiagnosticArray
    with Rig(ros_context) as rig:
        diag = rig.probe.create_publisher(DiagnosticArray, "/diagnostics", 10)
        assert spin_until(rig.ex, lambda: rig.retarget.measured.q is not None
                          and diag.get_subscription_count() > 0, 10.0)
        rig.play(_responses(8))
        diag.publish(_driver_diagnostics(temps={"LShoulderPitch": 75}, stiff={"RElbowRoll": 0.0,
                                                                              "LHipYawPitch": 0.1}))
        assert spin_until(rig.ex, lambda: len(rig.retarget.faults) == 4, 2.0), rig.retarget.faults
        n = len(rig.cmds)
        rig.play(_responses(20)[8:])
        out = {"LShoulderPitch", "RElbowRoll", "LHipYawPitch", "RHipYawPitch"}
        for _, c in _cycles(rig.cmds, rig.sent)[len(_cycles(rig.cmds[:n], rig.sent[:n])) + 1:]:
            assert out.isdisjoint(c) and len(c) == 20
        # Healthy again: commanded again, from where the robot holds it (no jump).
        diag.publish(_driver_diagnostics())
        assert spin_until(rig.ex, lambda: not rig.retarget.faults, 2.0)
        k = len(rig.cmds)
        t_held, held = rig.states[-1][0], rig.measured()
        rig.play(_responses(26)[20:])
        t_k, c = _cycles(rig.cmds[k:], rig.sent[k:])[0]
        assert out <= set(c)
        # Resumed from its measured angle, within its velocity limit since (no jump).
        i = nm.JOINT_NAMES.index("LShoulderPitch")
        step = abs(c["LShoulderPitch"] - held[i])
        # (+0.06 s: the measurement retarget resumed from may be a state older than the probe's
        # latest, with the held joint still settling towards its old target meanwhile.)
        assert step <= SCALE * VEL[i] * (t_k - t_held + 0.06), (step, t_k - t_held)
        _check_messages(rig.cmds[k:], rig.sent[k:], rig.states)


def test_naoqi_interface_without_naoqi_bridge_msgs_is_a_clear_start_up_error(installed_env):
    """Where naoqi_bridge_msgs is not installed, retarget -p interface:=naoqi stops at once
    with an error naming the package (and the default interface never needs it)."""
    from interaction_bringup.processes import executable
    env = dict(installed_env)
    tools = "ros2_tools"
    for k in ("PYTHONPATH", "AMENT_PREFIX_PATH", "LD_LIBRARY_PATH", "CMAKE_PREFIX_PATH"):
        env[k] = os.pathsep.join(p for p in env.get(k, "").split(os.pathsep) if tools not in p)
    r = subprocess.run([executable("nao_retarget", "retarget"), "--ros-args", "-p", "interface:=naoqi",
                        "-p", "balance:=false"], env=env, capture_output=True, text=True, timeout=120)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out[-2000:]
    assert "naoqi_bridge_msgs" in out and "Traceback" not in out, out[-2000:]


# -- SIGKILL under the real `ros2 launch` ------------------------------------------------------------
from test_ros2_cli import model, ros2_env  # noqa: E402,F401  (fixtures: the tools' environment, a model)


class LaunchLog:
    """The launch's output, read by a thread; the pids launch reports per node."""

    def __init__(self, proc):
        import re
        import threading
        self.lines, self.pids = [], {}
        pat = re.compile(r"\[INFO\] \[([a-z_]+)-\d+\]: process started with pid \[(\d+)\]")

        def read():
            for line in proc.stdout:
                self.lines.append(line)
                m = pat.search(line)
                if m:
                    self.pids.setdefault(m.group(1), []).append(int(m.group(2)))
        self.thread = threading.Thread(target=read, daemon=True)
        self.thread.start()

    def text(self):
        return "".join(self.lines)


DDS_PROFILE = INSTALL / "interaction_bringup" / "share" / "interaction_bringup" / "config" / "fastdds_discovery.xml"


def test_the_launchs_dds_profile_loads_in_fast_dds_and_announces_every_half_second():
    """pipeline.launch.py's dds_profile:=auto file: Fast DDS parses it (a bad file is only an
    "XMLPARSER Error" on stderr and the defaults silently) and its two changes are the 0.5 s
    participant announcement period and the 3 s lease (doc/real_nao.md has why)."""
    import sys
    import xml.etree.ElementTree as ET
    ns = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(DDS_PROFILE).getroot()
    part = root.find("p:participant", ns)
    assert part.get("is_default_profile") == "true"
    period = part.find("p:rtps/p:builtin/p:discovery_config/p:leaseAnnouncement", ns)
    assert (period.find("p:sec", ns).text, period.find("p:nanosec", ns).text) == ("0", "500000000")
    lease = part.find("p:rtps/p:builtin/p:discovery_config/p:leaseDuration", ns)
    assert (lease.find("p:sec", ns).text, lease.find("p:nanosec", ns).text) == ("3", "0")
    env = {**os.environ, "FASTRTPS_DEFAULT_PROFILES_FILE": str(DDS_PROFILE), "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
    r = subprocess.run([sys.executable, "-c", "import rclpy; rclpy.init(); rclpy.create_node('profile_probe'); "
                        "print('participant up')"], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "participant up" in r.stdout, r.stdout + r.stderr
    assert "XMLPARSER" not in r.stdout + r.stderr, r.stderr


def test_launch_refuses_a_dds_profile_that_is_not_a_file(ros2_env, model):
    r = subprocess.run(started_with(["ros2", "launch", "interaction_bringup", "pipeline.launch.py",
                                     f"model:={model}", "dds_profile:=/nonexistent/profile.xml"], "SIG_DFL"),
                       env=ros2_env, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert "dds_profile:=/nonexistent/profile.xml: no such file" in r.stdout + r.stderr, r.stdout + r.stderr


@pytest.mark.slow
def test_naoqi_launch_a_sigkilled_node_is_respawned_and_the_robot_never_moves_too_fast(ros2_env, model, ros_context):
    """`ros2 launch ... robot:=naoqi sim:=true` (the naoqi path on the simulator): SIGKILL
    interaction_inference, then retarget. Each is respawned (respawn:=true, the default) and the
    graph answers again within 3 s of the kill (responses, then /joint_angles); meanwhile
    retarget (inference killed) takes the robot towards rest, and no /joint_angles message, before,
    between or after, moves a joint faster than the velocity limit (DDS source timestamps)."""
    import signal
    from interaction_msgs.msg import InteractionResponse
    from sensor_msgs.msg import JointState
    JA = _joint_angles_type()
    ns = "/naoqi_kill"
    # Default signal dispositions whatever the test run inherited: `ros2 launch` does not take
    # back an inherited ignored SIGINT (test_ros2_cli says why that matters with respawn).
    launch = subprocess.Popen(
        started_with(["ros2", "launch", "interaction_bringup", "pipeline.launch.py", f"model:={model}",
                      f"namespace:={ns}", "robot:=naoqi", "sim:=true", "floating:=false", "markers:=false",
                      f"bag:={MARTIAL_ARTS / 'kick_left_low_03'}", "bag_loop:=true"], "SIG_DFL"),
        env=ros2_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    log = LaunchLog(launch)
    answers = {}
    try:
        with driver_and_executor(ros_context, name="kill_probe") as (probe, ex):
            cmds, sent, resp, states = [], [], [], []
            probe.create_subscription(JointState, f"{ns}/joint_states",
                                      lambda m, i: states.append((publish_time(i), m)), 1000)
            probe.create_subscription(JA, f"{ns}/joint_angles",
                                      lambda m, i: (cmds.append(m), sent.append(publish_time(i))), 1000)
            probe.create_subscription(InteractionResponse, f"{ns}/interaction/response",
                                      lambda m, i: resp.append(publish_time(i)), 1000)
            assert spin_until(ex, lambda: len(resp) > 10 and len(cmds) > 10, 120.0, 0.05), log.text()[-3000:]
            answers, kills = {}, {}
            for node, topic in (("interaction_inference", resp), ("retarget", sent)):
                pid = log.pids[node][-1]
                os.kill(pid, signal.SIGKILL)
                t_kill = time.time()
                kills[node] = t_kill
                assert spin_until(ex, lambda: any(t > t_kill + 0.3 for t in topic)
                                  and len(log.pids[node]) == 2, 10.0, 0.02), (node, log.text()[-3000:])
                answers[node] = min(t for t in topic if t > t_kill + 0.3) - t_kill
                # The respawned process has the launch's DDS profile (dds_profile:=auto).
                with open(f"/proc/{log.pids[node][-1]}/environ", "rb") as f:
                    environ = dict(kv.split(b"=", 1) for kv in f.read().split(b"\0") if b"=" in kv)
                assert environ.get(b"FASTRTPS_DEFAULT_PROFILES_FILE") == str(DDS_PROFILE).encode(), environ
                spin_until(ex, lambda: False, 1.0)
        _check_messages(cmds, sent, states)
        # 3 s is the target on a machine with a core per process; where the other work on the
        # machine oversubscribes its cores (load average > cores), every process start and DDS
        # discovery is slowed in proportion, and so is the bound.
        load = os.getloadavg()[0] / (os.cpu_count() or 1)
        print(f"answers again after SIGKILL (s): {answers}, load {load:.1f} per core")
        # The target, 3 s. Measured idle with every participant on the discovery profile
        # (the launch's nodes, and this process through scripts/env.sh): 1.3-2.2 s over 16 kills.
        assert all(a < 3.0 * max(1.0, load) for a in answers.values()), (answers, load)
        # Inference dead: once retarget's timeout (1 s) passed without responses, its commands
        # head for the rest posture (each one closer), within the velocity limit (checked above).
        rest = np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES])
        t0 = kills["interaction_inference"]
        resting = [np.abs(_vector(c) - rest).max() for t, c in _cycles(cmds, sent)
                   if t0 + 1.0 < t < t0 + answers["interaction_inference"] and len(c) == 24]
        # Until retarget hears the respawned inference (maybe before this probe does): closer to
        # rest each command, reaching it (at rest retarget stops repeating itself).
        k = next((i for i in range(1, len(resting)) if resting[i] > resting[i - 1] + 1e-6), len(resting))
        if answers["interaction_inference"] > 1.5:
            assert k >= 1 and (k >= 3 or resting[k - 1] < 0.05), resting
    finally:
        os.killpg(launch.pid, signal.SIGINT)
        try:
            launch.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
            launch.wait()
        log.thread.join(timeout=5)
    out = log.text()
    assert "Traceback" not in out, out[-4000:]
    assert launch.returncode == 0, out[-4000:]


def test_two_sensors_on_the_skeleton_topic_ingest_follows_one_and_says_which(ros_context):
    """Two publishers on human/joint_states (two sensors: frame_ids 'mocap' and 'kinect2', the
    second seeing the partner 0.4 rad off): every posture out is the followed sensor's; when it
    falls silent for max_gap the ingest follows the other, and it logs both events."""
    from interaction_learning.nodes.skeleton_ingest import SkeletonIngestNode
    from interaction_msgs.msg import AgentPosture
    from sensor_msgs.msg import JointState
    from ros_helpers import bag_messages
    frames = [m for _, m in bag_messages(MARTIAL_ARTS / "kick_left_low_03")]
    node = SkeletonIngestNode(context=ros_context, parameter_overrides=[
        Parameter("input_qos", value="reliable"), Parameter("max_gap", value=0.3)])
    with driver_and_executor(ros_context, node, name="sensor_a") as (a, ex):
        import rclpy
        b = rclpy.create_node("sensor_b", context=ros_context)
        ex.add_node(b)
        try:
            out = []
            a.create_subscription(AgentPosture, "/interaction/observed", out.append, 100)
            pubs = {"mocap": a.create_publisher(JointState, "/human/joint_states", 10),
                    "kinect2": b.create_publisher(JointState, "/human/joint_states", 10)}
            assert spin_until(ex, lambda: node.count_publishers(node.input_topic) == 2
                              and all(p.get_subscription_count() for p in pubs.values()))

            def send(k, who):
                for frame_id in who:
                    m = JointState(name=frames[k].name, position=list(np.asarray(frames[k].position)
                                                                      + (0.4 if frame_id == "kinect2" else 0.0)))
                    m.header.stamp = node.get_clock().now().to_msg()
                    m.header.frame_id = frame_id
                    pubs[frame_id].publish(m)
            t0 = time.monotonic()
            for k in range(45):                        # 1.5 s at 30 Hz: both sensors
                spin_until(ex, lambda: time.monotonic() >= t0 + k / 30, 1.0, step=0.005)
                # 'mocap' first, then both, in alternating order
                send(k, ("mocap",) if k == 0 else ("mocap", "kinect2") if k % 2 else ("kinect2", "mocap"))
            spin_until(ex, lambda: False, 0.2)
            assert node.sources.following == "mocap" and node.ignored["kinect2"] >= 40
            both = [np.asarray(m.angles) for m in out if m.tracking_state == AgentPosture.TRACKING_TRACKED]
            assert len(both) >= 12
            # The followed sensor's partner: within the motion of one frame of 'mocap', never 0.4 off.
            ref = np.array([f.position for f in frames[:45]])
            for v in both:
                assert np.abs(ref - v).mean(axis=1).min() < 0.05
            n = len(out)
            t1 = time.monotonic()
            for k in range(45, 90):                    # 'mocap' silent: the ingest moves to 'kinect2'
                spin_until(ex, lambda: time.monotonic() >= t1 + (k - 45) / 30, 1.0, step=0.005)
                send(k, ("kinect2",))
            spin_until(ex, lambda: False, 0.2)
            assert node.sources.following == "kinect2"
            later = [np.asarray(m.angles) for m in out[n:] if m.tracking_state == AgentPosture.TRACKING_TRACKED]
            ref_b = np.array([f.position for f in frames[45:90]]) + 0.4
            assert later and all(np.abs(ref_b - v).mean(axis=1).min() < 0.05 for v in later)
        finally:
            ex.remove_node(b)
            b.destroy_node()
