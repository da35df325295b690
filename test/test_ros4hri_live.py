"""ROS4HRI bodies over real DDS: a real NuiSI partner streamed by the detector stand-in
(hri_body_stream) as tf frames and tracked ids into skeleton_ingest input_type ros4hri and
interaction_inference, and retarget's commands. The same recording through Skeleton3D answers
the same; a passer-by and a bystander never take the robot over; the partner leaving sends the
robot to rest; a new partner is followed within 1 s; every command is inside the safety
filter's velocity and acceleration limits; bad input (flickering and swapped ids, a missing
link, ten bodies, a body 20 m away, NaN frames) kills no node."""
import time

import numpy as np
import pytest

from conftest import driver_and_executor, shared_path, spin_until
from ros_helpers import Proc


def _needs_ros4hri():
    for pkg in ("hri_msgs", "tf2_msgs"):
        try:
            __import__(f"{pkg}.msg")
        except ImportError:
            pytest.skip(f"{pkg} is not installed here: source build/ros2_tools/install/setup.bash "
                        f"(built from ../shared/ros2_tools) to run the ROS4HRI tests")


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A PM-IM model of NuiSI waves and high fives on the joints ROS4HRI has (no mid-spine
    'torso'), and a held-out wave as a Skeleton3D bag."""
    _needs_ros4hri()
    from interaction_learning.bagio import write_trial_bag
    from interaction_learning.importers import nuisi
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.model_io import save_library
    folder = shared_path("mocap", "nuisi", "v1")
    trials = nuisi.load_v1_pair(folder, "wave1")[:6] + nuisi.load_v1_pair(folder, "highfive1")[:6]
    keep = [i for i, j in enumerate(trials[0].partner_joints) if j != "torso"]
    for t in trials:
        t.partner = t.partner[:, keep]
        t.partner_joints = tuple(t.partner_joints[i] for i in keep)
    held = trials.pop(2)
    demos = {}
    for t in trials:
        demos.setdefault(t.behavior, []).append(t.features())
    lib = InteractionLibrary("pm_im", n_states=8, n_iter=10, random_state=0).fit(demos)
    tmp = tmp_path_factory.mktemp("ros4hri")
    model = tmp / "nuisi9.npz"
    save_library(model, lib, list(held.controlled_joints), list(held.partner_joints), 10.0,
                 features="positions")
    bag = write_trial_bag(tmp / "held_wave", held)
    return {"model": str(model), "bag": str(bag), "frames": held.n_frames, "held": held}


def _scene(recording, **kw):
    """The stand-in's scene in-process (same seed: the same body ids)."""
    from interaction_learning.hri_scene import Scene, load_partner
    return Scene(load_partner(recording["bag"]), **kw)


def _ingest(recording, input_type, *params, env=None):
    args = ["--ros-args", "-p", f"input_type:={input_type}", "-p", f"model:={recording['model']}",
            "-p", "input_qos:=reliable"]
    for p in params:
        args += ["-p", p]
    return Proc("skeleton_ingest", *args, env=env)


def _stream(recording, *args, env=None):
    return Proc("hri_body_stream", recording["bag"], "--settle", "2.0", "--wait-subscribers", "30",
                *args, env=env)


def _wait_chain(node, ex, subscribers_of_observed=1):
    assert spin_until(ex, lambda: node.count_publishers("/interaction/observed") > 0
                      and node.count_subscribers("/interaction/observed") >= subscribers_of_observed
                      and node.count_publishers("/interaction/response") > 0, 30.0)
    spin_until(ex, lambda: False, 2.0)        # ingest and inference match each other too


def _responses_of(recording, installed_env, ros_context, output, input_type):
    from interaction_msgs.msg import InteractionResponse
    ingest = _ingest(recording, input_type, "hold_time:=0.0", env=installed_env)
    inference = Proc("interaction_inference", "--ros-args", "-p", f"model:={recording['model']}",
                     env=installed_env)
    with driver_and_executor(ros_context, name=f"probe_{input_type}") as (node, ex):
        got = []
        node.create_subscription(InteractionResponse, "/interaction/response", got.append, 500)
        stream = None
        try:
            _wait_chain(node, ex)
            stream = _stream(recording, "--output", output, env=installed_env)
            spin_until(ex, lambda: not stream.alive(), 60.0)
            spin_until(ex, lambda: len(got) >= recording["frames"], 10.0)
        finally:
            out_s = stream.stop() if stream else ""
            out_inf, out_ing = inference.stop(), ingest.stop()
    assert "Traceback" not in out_s + out_inf + out_ing, (out_s, out_ing, out_inf)
    return np.array([r.positions for r in got]), out_ing


def test_ros4hri_responses_equal_the_skeleton3d_path(recording, installed_env, ros_context):
    hri, log_hri = _responses_of(recording, installed_env, ros_context, "ros4hri", "ros4hri")
    s3d, log_s3d = _responses_of(recording, installed_env, ros_context, "skeleton3d", "skeleton3d")
    T = recording["frames"]
    assert len(hri) == len(s3d) == T, (len(hri), len(s3d), T, log_hri[-2000:])
    np.testing.assert_allclose(hri, s3d, atol=1e-6, rtol=0)
    assert np.abs(hri - s3d).max() < 1e-9            # float64 tf frames: far below the target
    assert np.ptp(hri, axis=0).max() > 0.05          # the robot's answer moves (a real wave)


def _followed_log(node):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from interaction_msgs.msg import FollowedPartner
    got = []
    node.create_subscription(FollowedPartner, "/interaction/followed_partner",
                             lambda m: got.append((time.monotonic(), m)),
                             QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    return got


@pytest.mark.parametrize("input_type,selection,seed", [("ros4hri", "nearest", 1),
                                                       ("ros4hri", "engaged", 2),
                                                       ("skeleton3d", "nearest", 3)])
def test_passer_by_and_bystander_never_take_over(recording, installed_env, ros_context,
                                                 input_type, selection, seed):
    scenario = ["--partner-distance", "2.0", "--passer-at", "1.0", "--passer-speed", "1.0",
                "--bystander-offset", "1.0", "--loops", "2", "--seed", str(seed), "--settle", "1.0"]
    scene = _scene(recording, partner_distance=2.0, passer_at=1.0, passer_speed=1.0,
                   bystander_offset=1.0, loops=2, seed=seed)
    ingest = _ingest(recording, input_type, f"body_selection:={selection}", env=installed_env)
    with driver_and_executor(ros_context, name="probe_policy") as (node, ex):
        followed = _followed_log(node)
        stream = None
        try:
            assert spin_until(ex, lambda: node.count_publishers("/interaction/followed_partner"), 30.0)
            out = ["--output", "ros4hri" if input_type == "ros4hri" else "skeleton3d"]
            if selection == "engaged":
                out.append("--persons")
            stream = _stream(recording, *out, *scenario, env=installed_env)
            spin_until(ex, lambda: not stream.alive(), 90.0)
            spin_until(ex, lambda: False, 1.0)
        finally:
            out_s = stream.stop() if stream else ""
            log = ingest.stop()
    assert "Traceback" not in out_s + log, log[-3000:]
    bodies = [m.body_id for _, m in followed if m.body_id]
    assert bodies and set(bodies) == {scene.partner_id(0)}, ([(m.body_id, m.detail) for _, m in followed],
                                                             scene.passer_id, scene.bystander_id())
    from interaction_msgs.msg import FollowedPartner as F
    reasons = {m.reason for _, m in followed if m.body_id}
    assert reasons <= {F.REASON_NEAREST, F.REASON_ENGAGED, F.REASON_HELD}, reasons
    assert sum(m.partner_changed for _, m in followed) == 1         # the first follow only
    if selection == "engaged":
        assert followed[-1][1].person_id == "person_partner"


class SafetyRecorder:
    """retarget's safety filter, every call's (clock reading, output) recorded: the commands'
    limits are checked on the filter's own wall-clock readings, not on delivery times."""

    def __init__(self, safety):
        self.__dict__["_inner"] = safety
        self.__dict__["calls"] = []

    def __call__(self, q, now):
        out = self._inner(q, now)
        self.calls.append((float(now), out.copy(), False))
        return out

    def reset(self, q=None):
        self._inner.reset(q)
        self.calls.append((None, self._inner.last.copy(), True))

    def towards_rest(self, now):
        return self(self._inner.rest, now)

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def __setattr__(self, name, value):
        setattr(self._inner, name, value)


def _over_limits(calls, safety) -> list:
    """The calls whose command moved faster than max_speed or changed velocity faster than
    max_acceleration over the elapsed clock time (velocity 0 after a reset or a silence longer
    than max_dt)."""
    bad, prev_t, prev_q, v = [], None, None, np.zeros_like(safety.max_speed)
    for k, (t, q, is_reset) in enumerate(calls):
        if is_reset:
            prev_t, prev_q, v = None, q, np.zeros_like(v)
            continue
        if prev_t is not None:
            elapsed = max(t - prev_t, 0.0)
            if elapsed > safety.max_dt:
                v, elapsed = np.zeros_like(v), safety.max_dt
            if elapsed >= 1e-6:
                step = np.abs(q - prev_q)
                if np.any(step > safety.max_speed * max(t - prev_t, 0.0) + 1e-9):
                    bad.append((k, "velocity", float((step / max(t - prev_t, 1e-12) / safety.max_speed).max())))
                v_new = (q - prev_q) / elapsed
                if np.any(np.abs(v_new - v) > safety.max_acceleration * elapsed + 1e-6):
                    bad.append((k, "acceleration", float(np.abs(v_new - v).max() / elapsed)))
                v = v_new
        prev_t = t if t is not None else prev_t
        prev_q = q
    return bad


@pytest.mark.parametrize("leave,arrive", [(3.0, 8.0), (3.0, 3.0)])
def test_partner_leaves_to_rest_and_a_new_partner_is_followed_within_1_s(
        recording, installed_env, ros_context, leave, arrive):
    """The partner leaves; a new one steps in 5 s later (the robot rests in between) or as the
    partner leaves (followed once the partner's keep_time is over: the hysteresis at work)."""
    from hri_msgs.msg import IdsList
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from nao_retarget import nao_model as nm
    from nao_retarget.nodes.retarget import RetargetNode
    from rclpy.parameter import Parameter
    scene = _scene(recording, leave_at=leave, new_partner_at=arrive, loops=4)
    retarget = RetargetNode(context=ros_context, parameter_overrides=[Parameter("balance", value=False)])
    recorder = retarget.safety = SafetyRecorder(retarget.safety)
    ingest = _ingest(recording, "ros4hri", env=installed_env)
    inference = Proc("interaction_inference", "--ros-args", "-p", f"model:={recording['model']}",
                     env=installed_env)
    with driver_and_executor(ros_context, retarget, name="probe_change") as (node, ex):
        followed = _followed_log(node)
        tracked, commands = [], []
        node.create_subscription(IdsList, "/humans/bodies/tracked",
                                 lambda m: tracked.append((time.monotonic(), list(m.ids))),
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        node.create_subscription(JointState, "/nao/joint_commands",
                                 lambda m: commands.append((time.monotonic(), np.array(m.position))), 1000)
        from interaction_msgs.msg import AgentPosture
        lost = []                 # the NOT_TRACKED postures: interaction_inference's restarts
        node.create_subscription(AgentPosture, "/interaction/observed", lambda m: lost.append(
            time.monotonic()) if m.tracking_state == m.TRACKING_NOT_TRACKED else None, 100)
        stream = None
        try:
            _wait_chain(node, ex)
            stream = _stream(recording, "--leave-at", str(leave), "--new-partner-at", str(arrive),
                             "--loops", "4", "--duration", "14", env=installed_env)
            spin_until(ex, lambda: not stream.alive(), 90.0)
            spin_until(ex, lambda: False, 1.0)
        finally:
            out_s = stream.stop() if stream else ""
            out_inf, out_ing = inference.stop(), ingest.stop()
    assert "Traceback" not in out_s + out_inf + out_ing, out_ing[-3000:]
    new = scene.new_partner_id
    seq = [m.body_id for _, m in followed if m.partner_changed]
    assert seq in ([scene.partner_id(0), "", new], [scene.partner_id(0), new]), \
        [(m.body_id, m.detail) for _, m in followed]
    # followed within 1 s of the first tracked list naming the new partner
    t_in = next(t for t, ids in tracked if new in ids)
    t_follow = next(t for t, m in followed if m.body_id == new)
    print(f"new partner followed {t_follow - t_in:.3f} s after the first tracked list naming it")
    assert t_follow - t_in <= 1.0, t_follow - t_in
    # the partner change restarted interaction_inference (a NOT_TRACKED posture)
    t_left = next(t for t, m in followed if m.partner_changed and m.body_id != scene.partner_id(0))
    t_left = min(t_left, t_follow)
    assert any(t_left - 0.5 < t <= t_follow + 0.1 for t in lost), (lost, t_left, t_follow)
    calls = [c for c in recorder.calls if not c[2]]
    assert len(calls) >= len(commands) > 50
    assert _over_limits(recorder.calls, recorder) == []
    if arrive - leave < 2.0:
        return
    # between the partner leaving and the new one: the robot went to rest
    before = [q for t, q in commands if t_left < t < t_in]
    rest = np.array([nm.REST_POSTURE[n] for n in nm.JOINT_NAMES])
    assert before, "no commands after the partner left"
    # (retarget stops once within 1e-6 rad of rest per joint, np.allclose: 1e-5 here)
    np.testing.assert_allclose(before[-1], np.clip(rest, recorder.lower, recorder.upper), atol=1e-5)
    # the new partner moves the robot again, and no command ever broke the limits
    after = [q for t, q in commands if t > t_follow]
    assert after and max(np.abs(q - before[-1]).max() for q in after) > 0.05
    published = np.array([q for _, q in commands])
    outputs = np.array([q for _, q, _ in calls])
    assert all(np.abs(outputs - q).max(axis=1).min() < 1e-12 for q in published[::10])


def test_bad_input_kills_no_node_and_sends_no_unsafe_command(recording, installed_env, ros_context):
    from sensor_msgs.msg import JointState
    from nao_retarget.nodes.retarget import RetargetNode
    from rclpy.parameter import Parameter
    retarget = RetargetNode(context=ros_context, parameter_overrides=[Parameter("balance", value=False)])
    recorder = retarget.safety = SafetyRecorder(retarget.safety)
    ingest = _ingest(recording, "ros4hri", "warn_period:=0.5", env=installed_env)
    inference = Proc("interaction_inference", "--ros-args", "-p", f"model:={recording['model']}",
                     env=installed_env)
    runs = [["--flicker", "--extra-bodies", "10", "--far-body", "20", "--duration", "4"],
            ["--swap-at", "1.5", "--bystander-offset", "1.0", "--missing-link", "l_elbow",
             "--nan-from", "2.0", "0.6", "--id-change-at", "3.0", "--duration", "5"],
            ["--leave-at", "1.5", "--occlude", "0.5", "0.3", "--duration", "3"]]
    outs = []
    with driver_and_executor(ros_context, retarget, name="probe_bad") as (node, ex):
        followed = _followed_log(node)
        commands = []
        node.create_subscription(JointState, "/nao/joint_commands",
                                 lambda m: commands.append(np.array(m.position)), 1000)
        try:
            _wait_chain(node, ex)
            for k, extra in enumerate(runs):
                stream = _stream(recording, "--seed", str(10 + k), "--settle", "0.5", *extra,
                                 env=installed_env)
                spin_until(ex, lambda: not stream.alive(), 90.0)
                outs.append(stream.stop())
                spin_until(ex, lambda: False, 1.5)
                assert ingest.alive() and inference.alive(), k
        finally:
            out_inf, out_ing = inference.stop(), ingest.stop()
    assert "Traceback" not in "".join(outs) + out_inf + out_ing, out_ing[-3000:]
    assert commands and np.all(np.isfinite(np.array(commands)))
    assert _over_limits(recorder.calls, recorder) == []
    q0 = recorder.calls[-1][1]                    # the check itself sees a jump and a jerk
    assert _over_limits([(0.0, q0, False), (0.05, q0 + 0.5, False)], recorder)[0][1] == "velocity"
    ramp = q0 + recorder.max_speed * 0.05 * 0.9
    assert [b[1] for b in _over_limits([(0.0, q0, False), (0.05, ramp, False)], recorder)] == ["acceleration"]
    # the log says what happened, once per warn_period at most
    for words in ("bodies at once", "link frames missing or stale", "skipped a transform",
                  "continues as body", "partner: "):
        assert words in out_ing, (words, out_ing[-4000:])
    assert out_ing.count("bodies at once") <= 4 / 0.5 + 2
    from interaction_msgs.msg import FollowedPartner as F
    assert any(m.reason == F.REASON_ID_CHANGE for _, m in followed)


def test_startup_fails_in_one_line_without_hri_msgs(installed_env, tmp_path):
    """Without hri_msgs (ros2_tools not sourced) input_type ros4hri stops at start-up with one
    clear line naming the package, and the stand-in too."""
    import os
    import subprocess
    env = dict(installed_env)
    for var in ("PYTHONPATH", "AMENT_PREFIX_PATH", "LD_LIBRARY_PATH", "CMAKE_PREFIX_PATH"):
        env[var] = os.pathsep.join(p for p in env.get(var, "").split(os.pathsep)
                                   if p and "ros2_tools" not in p)
    probe = subprocess.run(["python", "-c", "import hri_msgs.msg"], env=env, capture_output=True)
    if probe.returncode == 0:
        pytest.skip("hri_msgs is installed outside build/ros2_tools: cannot test its absence")
    p = Proc("skeleton_ingest", "--ros-args", "-p", "input_type:=ros4hri", env=env)
    p.popen.wait(timeout=60)
    out = p.stop()
    fatal = [ln for ln in out.splitlines() if "FATAL" in ln]
    assert p.popen.returncode == 1 and len(fatal) == 1, out
    assert "input_type ros4hri needs the hri_msgs package" in fatal[0] and "Traceback" not in out
    npz = tmp_path / "x.npz"
    from interaction_learning.importers import interchange, nuisi
    trial = nuisi.load_v1_pair(shared_path("mocap", "nuisi", "v1"), "wave1")[0]
    interchange.save(npz, trial)
    from interaction_bringup.processes import executable
    r = subprocess.run([executable("interaction_learning", "hri_body_stream"), str(npz),
                        "--wait-subscribers", "0"], env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "needs the hri_msgs package" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
