"""MuJoCo NAO: model compiles and is stable, postures are reached, rendering, the node."""
import os

import numpy as np
import pytest

from conftest import driver_and_executor, spin_until
from nao_retarget import nao_model as nm

from nao_sim_bridge.sim import NaoSim


@pytest.fixture
def sim():
    s = NaoSim(floating=True)
    yield s
    s.close()


def test_ten_seconds_of_random_commands_no_warning_no_nan(sim):
    rng = np.random.default_rng(0)
    lo, hi = sim.ctrl_lo, sim.ctrl_hi
    for k in range(50):                        # a new random in-range command every 0.2 s
        sim.set_command(sim.actuated, rng.uniform(lo, hi))
        sim.step(100)
        assert sim.stable(), f"unstable after {sim.time:.1f} s"
    assert sim.time == pytest.approx(10.0)
    assert sim.warning_count() == 0


def test_commanded_posture_reached_fixed_torso():
    """Fixed torso: a commanded posture is reached within 0.05 rad in 1.0 s."""
    s = NaoSim(floating=False)
    try:
        target = dict(nm.REST_POSTURE)
        target.update(LShoulderPitch=-0.5, LShoulderRoll=0.6, LElbowRoll=-1.0, RShoulderPitch=0.3,
                      HeadYaw=0.5, LHipPitch=-0.6, LKneePitch=1.0, LHipYawPitch=-0.3)
        rep = s.set_command(list(target), list(target.values()))
        assert rep.ok
        s.step(500)
        q, _, _ = s.joint_state()
        want = np.array([target[n] for n in nm.JOINT_NAMES])
        want[nm.JOINT_NAMES.index("RHipYawPitch")] = target["LHipYawPitch"]    # the coupling
        assert np.abs(q - want).max() < 0.05, dict(zip(nm.JOINT_NAMES, np.round(q - want, 3)))
    finally:
        s.close()


def test_standing_robot_stays_up(sim):
    sim.step(2500)
    assert sim.data.qpos[2] > 0.28 and sim.stable()


def test_bad_commands_rejected_or_clamped(sim):
    rep = sim.set_command(["NoSuchJoint", "LShoulderPitch", "HeadYaw"], [0.0, float("nan"), 99.0])
    assert rep.unknown == ["NoSuchJoint"] and rep.non_finite == ["LShoulderPitch"] and rep.clamped == ["HeadYaw"]
    sim.step(500)
    assert sim.stable()
    assert sim.joint_state()[0][nm.JOINT_NAMES.index("HeadYaw")] <= 2.0857 + 1e-3


def test_rendered_frame_shows_the_robot(sim):
    img = sim.render(160, 120)
    assert img.shape == (120, 160, 3)
    # Not blank: the robot (light grey) stands out against the floor and sky.
    assert img.std() > 10
    centre = img[30:100, 60:100].astype(float)
    bright = (centre.min(axis=2) > 150).mean()
    assert bright > 0.05


def test_sim_node_round_trip(ros_context, tmp_path):
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger
    from nao_sim_bridge.nodes.nao_sim import NaoSimNode
    node = NaoSimNode(context=ros_context, parameter_overrides=[
        Parameter("floating", value=False), Parameter("realtime", value=False),
        Parameter("steps_per_tick", value=25), Parameter("publish_rate", value=100.0),
        Parameter("snapshot_dir", value=str(tmp_path)), Parameter("snapshot_width", value=160),
        Parameter("snapshot_height", value=120), Parameter("publish_clock", value=True)])
    with driver_and_executor(ros_context, node, name="sim_driver") as (test, ex):
        from rosgraph_msgs.msg import Clock
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
        states, clocks = [], []
        test.create_subscription(JointState, "/nao/joint_states", states.append, 10)
        test.create_subscription(Clock, "/clock", clocks.append, 10)
        pub = test.create_publisher(JointState, "/nao/joint_commands", 10)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0 and states)
        cmd = dict(nm.REST_POSTURE, LShoulderPitch=-0.4, RElbowRoll=1.2, HeadPitch=0.3)
        msg = JointState(name=list(cmd), position=list(cmd.values()))
        for _ in range(5):
            pub.publish(msg)
            ex.spin_once(timeout_sec=0.01)
        t0 = node.sim.time
        assert spin_until(ex, lambda: node.sim.time > t0 + 1.0, 20.0)
        last = dict(zip(states[-1].name, states[-1].position))
        for k in ("LShoulderPitch", "RElbowRoll", "HeadPitch"):
            assert abs(last[k] - cmd[k]) < 0.05, (k, last[k])
        assert len(states[-1].velocity) == 24 and len(states[-1].effort) == 24
        # /clock carries the simulated time: a tick publishes its joint state and its clock with
        # the same sim stamp. The clock of the last joint state received may still be in flight
        # (realtime:=false ticks back to back): wait for it, then compare with the sim's time.
        want = states[-1].header.stamp
        assert spin_until(ex, lambda: any(c.clock == want for c in clocks), 5.0)
        assert 0 < want.sec + 1e-9 * want.nanosec <= node.sim.time + 1e-9      # sim time, not wall
        # A JointTrajectory command is followed as well (its last point).
        tpub = test.create_publisher(JointTrajectory, "/nao/joint_trajectory", 10)
        assert spin_until(ex, lambda: tpub.get_subscription_count() > 0)
        tr = JointTrajectory(joint_names=["LShoulderPitch"],
                             points=[JointTrajectoryPoint(positions=[0.5])])
        tpub.publish(tr)
        t1 = node.sim.time
        assert spin_until(ex, lambda: node.sim.time > t1 + 1.0, 20.0)
        last = dict(zip(states[-1].name, states[-1].position))
        assert abs(last["LShoulderPitch"] - 0.5) < 0.05
        pub.publish(JointState(name=["Bogus"], position=[1.0]))
        assert spin_until(ex, lambda: node.rejected == 1, 2.0)
        cli = test.create_client(Trigger, "/nao_sim/snapshot")
        assert spin_until(ex, cli.service_is_ready)
        fut = cli.call_async(Trigger.Request())
        assert spin_until(ex, fut.done, 20.0) and fut.result().success, fut.result().message
        assert os.path.getsize(fut.result().message) > 1000
        reset = test.create_client(Trigger, "/nao_sim/reset")
        fut = reset.call_async(Trigger.Request())
        assert spin_until(ex, fut.done) and fut.result().success
        assert node.sim.time < 0.1


def test_floating_sim_node_publishes_odometry(ros_context):
    """Floating base (the default): the torso's pose in the world comes with each joint state,
    stamped alike, standing upright on the floor; commands are ramped (command_interpolation)."""
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from nao_sim_bridge.nodes.nao_sim import NaoSimNode
    node = NaoSimNode(context=ros_context, parameter_overrides=[
        Parameter("realtime", value=False), Parameter("steps_per_tick", value=25),
        Parameter("publish_rate", value=100.0)])
    with driver_and_executor(ros_context, node, name="odom_driver") as (test, ex):
        odoms, states = [], []
        test.create_subscription(Odometry, "/nao/odom", odoms.append, 50)
        test.create_subscription(JointState, "/nao/joint_states", states.append, 50)
        assert node.sim.floating and node.interpolation == pytest.approx(0.1)
        assert spin_until(ex, lambda: len(odoms) > 20 and len(states) > 20, 20.0)
        o = odoms[-1]
        assert o.header.frame_id == "world" and o.child_frame_id == "torso"
        assert 0.28 < o.pose.pose.position.z < 0.34 and o.pose.pose.orientation.w > 0.99
        stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in states}
        assert (o.header.stamp.sec, o.header.stamp.nanosec) in stamps


def test_command_ramp_reaches_the_command_with_velocity_feed_forward():
    s = NaoSim(floating=False)
    try:
        q0 = s.setpoint()
        i = s.act_index["HeadYaw"]
        s.set_command(["HeadYaw"], [0.8], duration=0.2)
        s.step(50)                                      # half-way through the ramp
        assert s.setpoint()[i] == pytest.approx(q0[i] + 0.5 * (0.8 - q0[i]), abs=1e-9)
        s.step(200)
        assert abs(s.joint_state()[0][nm.JOINT_NAMES.index("HeadYaw")] - 0.8) < 0.02
    finally:
        s.close()
