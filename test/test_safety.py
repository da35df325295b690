"""Safety at the robot boundary in wall-clock time (issue 13, defect 1).

The filter is driven with adversarial targets and clock readings (property test, seeded), and
the retarget node with responses whose stamps jump, run backwards or stand still while they
arrive in bursts: every command must respect NAO's velocity limits (nao_model, the one source)
over the *elapsed* time, stay within the joint limits and be finite.
"""
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter

from conftest import driver_and_executor, publish_time, spin_until
from interaction_learning import skeleton as sk
from nao_retarget import nao_model as nm
from nao_retarget.safety import SafetyFilter

LOWER, UPPER, VEL = nm.limits()


def _adversarial_run(rng, n=400):
    """(clock readings, targets): bursts, tiny steps, jumps, gaps, NaN and backwards clocks;
    targets far outside the limits, 1e300, inf, NaN, reversals between the extremes."""
    t, times, targets = 100.0, [], []
    for _ in range(n):
        kind = rng.integers(8)
        if kind == 0:
            dt = 0.0                                   # burst: same reading
        elif kind == 1:
            dt = 10.0 ** rng.uniform(-9, -4)           # faster than any stamp advances
        elif kind == 2:
            dt = rng.uniform(0.2, 5.0)                 # silence
        elif kind == 3:
            dt = -rng.uniform(0, 1.0)                  # a clock going backwards (paranoia)
        else:
            dt = rng.uniform(0.001, 0.12)
        t = t + dt
        times.append(float("nan") if rng.random() < 0.02 else t)
        what = rng.integers(7)
        if what == 0:
            q = np.where(rng.random(24) < 0.5, 1e300, -1e300)
        elif what == 1:
            q = rng.choice([np.nan, np.inf, -np.inf, 3.0], 24)
        elif what == 2:
            q = np.where(rng.random(24) < 0.5, LOWER - 5, UPPER + 5)
        elif what == 3:
            q = UPPER if (len(targets) // 3) % 2 else LOWER  # reversals
        else:
            q = rng.uniform(LOWER - 0.5, UPPER + 0.5)
        targets.append(np.array(q, dtype=float))
    return times, targets


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("accel_time", [0.1, 0.0])
def test_filter_respects_limits_in_wall_clock_time_whatever_the_input(seed, accel_time):
    rng = np.random.default_rng(seed)
    f = SafetyFilter(velocity_scale=0.5, acceleration_time=accel_time, max_dt=0.2)
    start = rng.uniform(f.lower, f.upper)
    start[nm.JOINT_NAMES.index("RHipYawPitch")] = start[nm.JOINT_NAMES.index("LHipYawPitch")]
    f.reset(start)
    times, targets = _adversarial_run(rng)
    prev_q, t_max, v_prev = f.last.copy(), None, np.zeros(24)
    follower, leader = nm.JOINT_NAMES.index("RHipYawPitch"), nm.JOINT_NAMES.index("LHipYawPitch")
    for now, target in zip(times, targets):
        q = f(target, now)
        assert q.shape == (24,) and np.all(np.isfinite(q))
        assert np.all(q >= LOWER) and np.all(q <= UPPER)
        assert np.all(q >= f.lower - 1e-12) and np.all(q <= f.upper + 1e-12)
        assert q[follower] == q[leader]
        elapsed = 0.0 if t_max is None or not np.isfinite(now) else max(now - t_max, 0.0)
        # Velocity: over the elapsed clock time, whatever happened before.
        step = np.abs(q - prev_q)
        assert np.all(step <= 0.5 * VEL * elapsed * (1 + 1e-9) + 1e-12), (elapsed, step.max())
        # Acceleration: from rest after a silence longer than max_dt; calls less than 1 us
        # apart are holds (no motion, no change of velocity).
        if accel_time > 0 and elapsed >= 1e-6:
            dt = min(elapsed, 0.2)
            if elapsed > 0.2:
                v_prev = np.zeros(24)
            v = (q - prev_q) / dt
            assert np.all(np.abs(v - v_prev) <= f.max_acceleration * dt * (1 + 1e-6) + 1e-6)
            v_prev = v
        if np.isfinite(now):
            t_max = now if t_max is None else max(t_max, now)
        prev_q = q


def test_filter_reaches_a_reachable_target_and_the_rest_posture():
    f = SafetyFilter(velocity_scale=0.5, acceleration_time=0.1)
    goal = np.clip(f.rest + 0.4, f.lower, f.upper)
    goal[nm.JOINT_NAMES.index("RHipYawPitch")] = goal[nm.JOINT_NAMES.index("LHipYawPitch")]
    t = 0.0
    for _ in range(40):                       # 2 s at 20 Hz
        q = f(goal, t)
        t += 0.05
    np.testing.assert_allclose(q, goal, atol=1e-6)
    for _ in range(40):
        q = f.towards_rest(t)
        t += 0.05
    np.testing.assert_allclose(q, f.rest, atol=1e-6)


def test_filter_holds_on_a_clock_that_does_not_advance():
    f = SafetyFilter()
    f.reset()
    far = f.upper.copy()
    far[nm.JOINT_NAMES.index("RHipYawPitch")] = far[nm.JOINT_NAMES.index("LHipYawPitch")]
    for _ in range(1000):                     # 1000 commands in one instant: no motion
        q = f(far, 5.0)
    np.testing.assert_array_equal(q, f.rest)


@pytest.mark.parametrize("seed", range(3))
def test_a_held_joint_resumes_from_its_measurement_within_the_limits_since_it_was_measured(seed):
    """hold(mask, q, t): the held joints' next command is within max_speed * (now - t) of the
    measured q and accelerates from rest, however long ago the filter's previous call was
    (a joint resumed 25 ms after its measurement may not be credited the 100 ms before it);
    without t, or with a measurement from the future, they do not move at all."""
    rng = np.random.default_rng(seed)
    f = SafetyFilter(velocity_scale=0.5, acceleration_time=0.1, max_dt=0.2)
    leader, follower = nm.JOINT_NAMES.index("LHipYawPitch"), nm.JOINT_NAMES.index("RHipYawPitch")
    t, prev, v_prev = 0.0, f.last.copy(), np.zeros(24)
    for k in range(300):
        t_prev, t = t, t + rng.uniform(0.02, 0.25)
        held = rng.random(24) < 0.3
        if k % 3 == 0:
            t_meas = (None, float("nan"), t + 0.01, rng.uniform(t_prev - 0.1, t))[k % 4]
            meas = np.where(rng.random(24) < 0.05, np.nan, rng.uniform(f.lower, f.upper))
            f.hold(held, meas, t_meas)
            held &= np.isfinite(meas)
            held[follower] = held[leader]     # one motor: the follower is held with its leader
            start = np.where(held, f.last, prev)
            ok = t_meas is not None and np.isfinite(t_meas)
            since = max(t - t_meas, 0.0) if ok else 0.0
            credit = np.where(held, min(t - t_prev, since, 0.2), min(t - t_prev, 0.2))
            v0 = np.where(held, 0.0, v_prev if t - t_prev <= 0.2 else 0.0)
        else:
            start, credit = prev, np.full(24, min(t - t_prev, 0.2))
            v0 = v_prev if t - t_prev <= 0.2 else np.zeros(24)
        q = f(rng.uniform(LOWER - 0.5, UPPER + 0.5), t)
        assert q[follower] == q[leader]
        assert np.all(np.abs(q - start) <= f.max_speed * credit * (1 + 1e-9) + 1e-12)
        moving = credit > 0
        v = np.where(moving, (q - start) / np.where(moving, credit, 1.0), 0.0)
        assert np.all(np.abs(v - v0)[moving] <= (f.max_acceleration * credit)[moving] * (1 + 1e-6) + 1e-6)
        prev, v_prev = q, v


def _wall_clock_violations(sent, Q, slack):
    """Largest ratio of displacement to NAO's velocity limit times the publish interval
    (DDS source timestamps, + slack for timer jitter), over all pairs of commands. The node is
    set to 0.5 x the limits, which leaves a factor 2 for jitter on a loaded machine."""
    sent, Q = np.asarray(sent), np.asarray(Q)
    worst = 0.0
    for k in range(len(sent) - 1):
        d = np.abs(Q[k + 1:] - Q[k])                              # (n-k-1, 24)
        allowed = VEL[None, :] * (sent[k + 1:, None] - sent[k] + slack)
        worst = max(worst, float((d / allowed).max()))
    return worst


def test_retarget_node_limits_speed_in_wall_clock_time_under_adversarial_stamps(ros_context):
    """Responses in bursts (5 per spin), stamps jumping by 10 s, standing still or running
    backwards, postures alternating between extremes: the commands NAO receives never move
    faster than its velocity limits over the time that really passed (before the fix: 15x)."""
    from interaction_msgs.msg import InteractionResponse
    from nao_retarget.nodes.retarget import RetargetNode
    from sensor_msgs.msg import JointState
    node = RetargetNode(context=ros_context, parameter_overrides=[Parameter("timeout", value=0.3)])
    with driver_and_executor(ros_context, node, name="adversary") as (test, ex):
        cmds, sent = [], []

        def on_cmd(m, info):
            sent.append(publish_time(info))
            cmds.append(np.array(m.position))
        test.create_subscription(JointState, "/nao/joint_commands", on_cmd, 1000)
        pub = test.create_publisher(InteractionResponse, "/interaction/response", 1000)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        # Two extreme but valid postures: arms up / legs kneeling vs T-pose.
        up = np.zeros(54)
        for name, deg in (("LeftArm.x", -170), ("RightArm.x", -170), ("LeftUpLeg.x", -80),
                          ("LeftLeg.x", 110), ("RightUpLeg.x", -80), ("RightLeg.x", 110)):
            up[sk.ANGLE_NAMES.index(name)] = np.radians(deg)
        tpose = np.zeros(54)
        tpose[sk.ANGLE_NAMES.index("LeftArm.z")] = np.radians(90)
        tpose[sk.ANGLE_NAMES.index("RightArm.z")] = np.radians(-90)
        rng = np.random.default_rng(7)
        stamp = 1000
        t_end = time.monotonic() + 2.0
        k = 0
        while time.monotonic() < t_end:
            for _ in range(5):
                stamp += int(rng.choice([10 * 10 ** 9, 0, -3 * 10 ** 9, 10 ** 8]))
                stamp = max(stamp, 0)
                m = InteractionResponse(algorithm="pmim", behavior="x", joint_names=list(sk.ANGLE_NAMES),
                                        positions=(up if (k // 2) % 2 else tpose).tolist())
                m.header.stamp.sec, m.header.stamp.nanosec = stamp // 10 ** 9, stamp % 10 ** 9
                pub.publish(m)
                k += 1
            for _ in range(8):
                ex.spin_once(timeout_sec=0.0)
        # Then silence: the node goes to rest, also limited.
        spin_until(ex, lambda: False, 1.0)
        assert len(cmds) > 30, len(cmds)
        Q = np.array(cmds)
        assert np.all(np.isfinite(Q)) and np.all(Q >= LOWER) and np.all(Q <= UPPER)
        # The robot did move: it is not just standing still.
        assert np.abs(Q - Q[0]).max() > 0.5
        worst = _wall_clock_violations(sent, Q, slack=0.05)
        assert worst <= 1.0, f"commands moved {worst:.2f}x faster than allowed in wall-clock time"
