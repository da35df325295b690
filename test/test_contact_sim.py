"""The contact model at the simulated NAO through the whole ROS graph (issue 20, item 3):
`ros2 launch interaction_bringup pipeline.launch.py sim:=true input_type:=skeleton3d
contact_source:=model partner_to_robot:=...` (skeleton_ingest -> interaction_inference ->
retarget -> nao_sim over real DDS), a `meet` partner scaled to face the 58 cm NAO streamed as
Skeleton3D, measured from the simulator's own joint states and odometry
(studies/contact_sim.py), and the KTH giver (a real recording) the same way; and retarget
answering each response with its own frame's contact phase."""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, shared_path
from test_ros2_cli import ros2_env  # noqa: F401  (fixture: the standard tools' environment)


def _run_graph(env, out, *args):
    """python -m studies.contact_sim (it trains the model, launches the graph, streams the partner,
    measures): its JSON summary, after the checks every run must pass (every frame answered,
    the launch stopped cleanly on SIGINT, no fall, the phase ~1 on the contact frames and ~0 at
    rest, the figure)."""
    r = subprocess.run([sys.executable, "-m", "studies.contact_sim", "--out", str(out),
                        *args], env=env, cwd=REPO, capture_output=True, text=True, timeout=300)
    log = (out / "launch.log").read_text() if (out / "launch.log").exists() else ""
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:] + log[-3000:]
    s = json.loads((out / "contact_sim.json").read_text())
    print({k: v for k, v in s.items() if not isinstance(v, list)})
    assert s["responses"] == len(s["contact"]) and s["launch_returncode"] == 0, s
    assert "Traceback" not in log and log.count("process has finished cleanly") == 4, log[-3000:]
    assert s["mean_weight_contact"] > 0.9 and s["max_weight_rest"] < 0.05, s
    assert not s["fell"] and s["min_support_margin_cm"] > 1.0 and s["min_torso_height_m"] > 0.25, s
    from PIL import Image
    img = np.asarray(Image.open(s["figure"]).convert("L"), dtype=float)
    assert img.shape[0] > 300 and img.shape[1] > 1000 and img.std() > 10
    return s


@pytest.mark.slow
def test_whole_graph_brings_the_nao_hand_to_the_partners(ros2_env, tmp_path):  # noqa: F811
    """The issue's simulation target through the ROS graph, the meet partner (the hands touch):
    on the contact frames the NAO's hand (the simulator's measured state) is within 3 cm of its
    contact target on >= 90 % of them, that target being the partner's hand itself (in reach),
    driven by the published p(contact); no fall. Measured (24 runs): 10 contact frames, 100 %
    within 3 cm, median 1.5 cm (0.9-1.6), max 1.7 cm (1.3-2.7: the first frame, the later the
    more loaded the machine); within the contact radius scaled to NAO (1.6 cm) on 60-70 %;
    support margin >= 5.6 cm; ~13 s."""
    s = _run_graph(ros2_env, tmp_path, "--namespace", "/contact_sim_test")
    assert len(s["contact"]) == 30 and s["frames"] >= 8
    assert s["within_3cm"] >= 0.9 and s["median_to_target_cm"] < 2.5, s
    assert s["reachable"] == 1.0 and s["median_to_partner_cm"] < 2.5 and s["within_radius"] > 0.3
    # before the contact phase the hand is at the response's own target, 20 cm away
    assert min(s["to_target_cm"][:5]) > 10.0


@pytest.mark.slow
def test_whole_graph_kth_giver_in_front_of_the_nao(ros2_env, tmp_path):  # noqa: F811
    """A real recording's partner: the KTH giver, scaled to face the NAO, through the same
    graph with a model trained by `train --contact-adapt --contact-threshold 0.45` on the
    recording. The giver's scaled hand is beyond NAO's reach: the contact target is it pulled
    into reach, and the NAO's hand comes within the contact radius scaled to NAO (16 cm) of the
    giver's on every contact frame. Measured (11 runs): 8 contact frames, within 3 cm of the
    target on 7 of them in 8 runs, 8 in 3 (the first, arriving, is 2.9-3.5 cm), median 0.8 cm;
    12.4 cm from the giver's hand; support margin 4.3 cm; ~16 s."""
    shared = shared_path("mocap", "kth_handover").parents[1]
    s = _run_graph(ros2_env, tmp_path, "--data", "kth", "--shared", str(shared),
                   "--namespace", "/contact_sim_kth_test")
    assert len(s["contact"]) == 67 and s["frames"] == 8
    assert s["within_3cm"] >= 7 / 8 and s["median_to_target_cm"] < 1.5, s
    assert max(s["to_target_cm"][k] for k, c in enumerate(s["contact"]) if c) < 4.0, s
    assert s["reachable"] == 0.0 and s["within_radius"] == 1.0, s


def _sim_messages(sim, stamp_ns, dx=0.0):
    """nao_sim's JointState + Odometry of ``sim``'s state (the torso ``dx`` m further along x),
    stamped ``stamp_ns``."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from interaction_ros.stamps import ns_to_stamp
    q, _, _ = sim.joint_state()
    js = JointState(name=sim.joint_names, position=q.tolist())
    od = Odometry()
    js.header.stamp = od.header.stamp = ns_to_stamp(stamp_ns, type(js.header.stamp))
    p, o = od.pose.pose.position, od.pose.pose.orientation
    p.x, p.y, p.z = (float(x) for x in sim.data.qpos[:3] + [dx, 0, 0])
    o.w, o.x, o.y, o.z = (float(x) for x in sim.data.qpos[3:7])
    return js, od


def test_measure_reads_the_hand_from_the_simulators_messages():
    """contact_graph.measure rebuilds the NAO from nao_sim's JointState + Odometry: with the
    partner's hand put where the simulated gripper is (NAO's torso frame, at the standing
    height), the measured hand is on it; per frame the state of one period later is used;
    bad input is a one-line error naming what is missing."""
    import mujoco
    from nao_retarget.balance import BalanceIK
    from studies.contact_graph import measure
    from nao_sim_bridge.sim import NaoSim
    sim = NaoSim(floating=True)
    try:
        sim.step(200)
        site = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "r_gripper")
        t0 = 10**12
        # 50 Hz for 0.6 s, the robot 1 mm further each message
        msgs = [_sim_messages(sim, t0 + k * 20_000_000, 1e-3 * k) for k in range(30)]
        origin = np.r_[sim.data.qpos[:2], BalanceIK().standing_height]
        hand = sim.data.site_xpos[site] - origin
    finally:
        sim.close()
    T = 3
    P = np.zeros((T, 4, 3))
    P[:, 3] = hand
    scene = {"partner_torso": P, "hand": 3, "contact": np.array([False, True, True]),
             "radius": 0.05, "scale": 0.32, "joints": ["pelvis", "a", "b", "right_hand"]}
    times = t0 * 1e-9 + 0.1 * np.arange(T)
    out = measure(scene, times, [m[0] for m in msgs], [m[1] for m in msgs])
    assert out["frames"] == 2 and out["within_3cm"] == 1.0 and not out["fell"]
    np.testing.assert_allclose(out["to_partner"], 0.0, atol=1e-5)     # um: the state round trip
    # frame k (0.1 s apart): the state stamped one period later, message 5 k + 5
    np.testing.assert_allclose(out["hand"], origin + hand + np.outer(1e-3 * (5 * np.arange(T) + 5),
                                                                     [1, 0, 0]), atol=1e-5)
    with pytest.raises(ValueError, match="2 frame times for a scene of 3 frames"):
        measure(scene, times[:2], [m[0] for m in msgs], [m[1] for m in msgs])
    with pytest.raises(ValueError, match="no nao/joint_states with a matching nao/odom"):
        measure(scene, times, [m[0] for m in msgs], [])


def test_launch_refuses_a_contact_radius_that_is_not_metres(ros2_env):  # noqa: F811
    """pipeline.launch.py's contact arguments: a radius that is not a number is a one-line
    error naming the argument, before any node starts."""
    from ros_helpers import started_with
    r = subprocess.run(started_with(["ros2", "launch", "interaction_bringup", "pipeline.launch.py",
                                     "model:=/nonexistent.npz", "contact_radius:=five"], "SIG_DFL"),
                       env=ros2_env, capture_output=True, text=True, timeout=60)
    out = r.stdout + r.stderr
    assert r.returncode != 0 and "contact_radius:='five' must be metres" in out, out
    assert "process started" not in out, out


def _response(stamp_s):
    from interaction_msgs.msg import InteractionResponse
    names = [f"{j}.{a}" for j in ("pelvis", "left_shoulder", "right_shoulder", "right_hand")
             for a in "xyz"]
    pose = np.array([[0, 0, 0], [0, 0.2, 0.4], [0, -0.2, 0.4], [0.25, -0.2, 0.3]])
    m = InteractionResponse(joint_names=names, positions=pose.ravel().tolist())
    m.header.stamp.sec, m.header.stamp.nanosec = int(stamp_s), int(round(stamp_s % 1 * 1e9))
    return m


def _phase(stamp_s, p):
    from interaction_msgs.msg import ContactPhase
    m = ContactPhase(controlled_joints=["right_hand"], partner_joints=["right_hand"], weights=[p])
    m.header.stamp.sec, m.header.stamp.nanosec = int(stamp_s), int(round(stamp_s % 1 * 1e9))
    return m


def test_retarget_answers_a_response_with_its_own_frames_phase(ros_context):
    """contact_source model: once the phases follow the responses, a response taken before its
    own frame's ContactPhase (the two topics may be taken in either order) waits for it and is
    answered with it, not with the previous frame's (the race that sent NAO's arm into another
    IK branch at the contact onset in ~1 of 8 graph runs); a phase that never comes releases it
    at the next response or after PHASE_WAIT; the geometric source never waits."""
    import time
    from geometry_msgs.msg import Point
    from rclpy.parameter import Parameter
    from interaction_msgs.msg import Skeleton3D
    from nao_retarget.nodes.retarget import PHASE_WAIT, RetargetNode
    node = RetargetNode(context=ros_context, parameter_overrides=[
        Parameter("contact_radius", value=0.05), Parameter("contact_source", value="model")])
    try:
        node.on_partner(Skeleton3D(joint_names=["pelvis", "right_hand"],
                                   positions=[Point(), Point(x=0.15, y=-0.1, z=0.15)]))
        for k in range(3):                       # phase k before response k: in step
            node.on_contact_phase(_phase(100 + 0.1 * k, 0.0))
            node.on_response(_response(100 + 0.1 * k))
        assert node.commands == 3 and node._held is None and node.contact.weight == 0.0
        node.on_response(_response(100.3))       # taken before its phase: held
        assert node.commands == 3 and node._held is not None
        node.on_contact_phase(_phase(100.3, 1.0))  # its phase: answered with p = 1
        assert node.commands == 4 and node._held is None and node.contact.weight == 1.0
        node.on_response(_response(100.4))       # held; its phase never comes
        assert node.commands == 4
        node.on_response(_response(100.5))       # the next response releases it (latest
        assert node.commands == 6 and node._held is None     # phase); out of step: no wait
        node.on_contact_phase(_phase(100.5, 1.0))  # in step again
        node.on_response(_response(100.6))       # held; its phase never comes
        assert node.commands == 6 and node._held is not None
        time.sleep(PHASE_WAIT + 0.01)
        node.check_timeout()                     # the rest timer releases it
        assert node.commands == 7 and node._held is None and node.contact.weight == 1.0
        # a phase stamped otherwise than the responses (not in step): never waits
        node.on_contact_phase(_phase(5.0, 0.0))
        node.on_response(_response(100.7))
        assert node.commands == 8 and node.contact.weight == 0.0
        assert node.set_parameters([Parameter("contact_source", value="geometric")])[0].successful
        node.on_contact_phase(_phase(100.7, 1.0))
        node.on_response(_response(100.8))
        assert node.commands == 9 and node._held is None
    finally:
        node.destroy_node()
