"""teach: teach the running robot a new behaviour by showing it, live.

usage: ros2 run interaction_learning teach [--ros-args -p name:=value ...]

Action   ~/teach         (interaction_msgs/TeachBehavior): record a session of two people
                         (the partner and the person the robot will play) demonstrating the
                         behaviour `behavior`; it ends after `duration` s, on ~/end_session, at
                         max_repetitions, or at max_duration; cancel drops it. Then: the
                         repetitions are found (rest -> motion -> rest), written as
                         demonstration bags, the library retrained with them (the other
                         behaviours kept) in a separate process, cross-validated, and the new
                         model swapped into interaction_inference through its ~/load_model
                         (the same checks); otherwise the running model stays and the result
                         says why. Feedback: phase, repetitions found, their lengths, progress.
Service  ~/start        (interaction_msgs/StartTeaching): the same session for `ros2 service
                         call` (the answer: started or why not; the outcome on summary_topic).
Service  ~/end_session   (std_srvs/Trigger): end the recording of the running session.
Service  ~/forget        (interaction_msgs/ForgetBehavior): retrain without a behaviour, swap.
Subscribes input_topic   (input_type skeleton3d: interaction_msgs/Skeleton3D, every body, its
                         body_id; azure_kinect: visualization_msgs/MarkerArray; default
                         human/skeleton or body_tracking_data; sensor-data QoS)
Publishes  summary_topic (std_msgs/String, JSON: the session's repetitions, count and lengths,
                         and every outcome; default teach/summary)
Parameters library_dir (the taught behaviours' bags), model_dir (the model files written),
           inference_node (the interaction_inference node whose ~/load_model is called,
           relative: in this node's namespace), algorithm, rate (Hz), algorithm_params (JSON),
           input_type, input_topic, up_rotation, min_confidence, demonstrator_spot (x, y m in
           the robot's torso frame: the demonstrator stands there), partner_to_robot (the
           skeleton frame in the robot's, x y z qx qy qz qw), min_repetitions, max_duration (s),
           leave_gap (s: a person unseen this long mid-session has left), the segmentation's
           seg_high, seg_low, seg_smooth, seg_merge, seg_min_length, seg_max_length,
           seg_pad_before, seg_pad_after, seg_join (interaction_learning.segmentation), train_timeout (s),
           summary_period (s). Set at run time, every parameter but the topics, input_type,
           library_dir and model_dir (read-only) takes effect from the next session.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.task import Future
from std_msgs.msg import String
from std_srvs.srv import Trigger

from interaction_msgs.action import TeachBehavior
from interaction_msgs.msg import Skeleton3D
from interaction_msgs.srv import ForgetBehavior, LoadModel, StartTeaching

from interaction_ros.topics import BODY_TRACKING_DATA, HUMAN_SKELETON, qos
from interaction_ros.stamps import stamp_to_ns
from ..contract import MODEL_RATE_HZ
from .. import teaching as tc
from interaction_ros.node import LeanNode, declare, declare_attribute, declare_topic, install_validation, run_node

import inspect as _inspect

from ..segmentation import RepetitionSegmenter as _Seg

_SEG_DEFAULTS = {k: p.default for k, p in _inspect.signature(_Seg).parameters.items()}
SEG_PARAMS = (("high", _SEG_DEFAULTS["high"], 0.0, 1.0, "motion: fraction of the rest-to-peak range a repetition "
               "must exceed"),
              ("low", _SEG_DEFAULTS["low"], 0.0, 1.0, "rest: fraction of the range below which a person is at rest"),
              ("smooth", _SEG_DEFAULTS["smooth_s"], 0.0, 5.0, "smoothing of the motion signal, s"),
              ("merge", _SEG_DEFAULTS["merge_s"], 0.0, 10.0, "motion closer than this is one repetition, s"),
              ("min_length", _SEG_DEFAULTS["min_length"], 0.1, 60.0, "shortest repetition, s"),
              ("max_length", _SEG_DEFAULTS["max_length"], 0.2, 300.0, "longest repetition, s (longer: split)"),
              ("pad_before", _SEG_DEFAULTS["pad_before"], -5.0, 5.0, "rest kept before the motion onset, s (< 0: cut)"),
              ("pad_after", _SEG_DEFAULTS["pad_after"], -5.0, 5.0, "rest kept after the motion ends, s"),
              ("join", _SEG_DEFAULTS["join_s"], 0.0, 60.0, "a too short motion this close to a "
               "repetition joins it (else it is dropped), s"))


class TeachNode(LeanNode):
    """teach node (see the module docstring)."""

    node_name = "teach"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        home = os.path.join(os.path.expanduser("~"), ".ros", "interaction_learning")
        self.library_dir = declare(self, "library_dir", os.path.join(home, "taught"),
                                   "folder of the taught behaviours' demonstration bags",
                                   read_only=True)
        self.model_dir = declare(self, "model_dir", os.path.join(home, "models"),
                                 "folder of the model files teaching writes", read_only=True)
        declare_attribute(self, "inference_node", "interaction_inference", "the "
                          "interaction_inference node whose ~/load_model swaps the model in")
        declare_attribute(self, "algorithm", "ppca_im", "the algorithm of the retrained library",
                          choices=self._algorithms())
        declare_attribute(self, "rate", MODEL_RATE_HZ, "model rate, Hz", min_value=1.0,
                          max_value=120.0)
        declare_attribute(self, "algorithm_params", "{}", "the algorithm's parameters, JSON "
                          "(train's options by their parameter names, e.g. {\"tau\": 5})")
        self.input_type = declare(self, "input_type", "skeleton3d", "the live bodies: "
                                  "skeleton3d (every body its own Skeleton3D with body_id) or "
                                  "azure_kinect (MarkerArray)", choices=("skeleton3d", "azure_kinect"),
                                  read_only=True)
        topic = declare_topic(self, "input_topic", "", "the bodies' topic ('' = the input "
                              "type's usual one)")
        self._up = np.reshape(self._numbers("up_rotation", [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]), (3, 3))
        declare_attribute(self, "min_confidence", 0.5, "joints below this confidence are held",
                          min_value=0.0, max_value=1.0)
        declare_attribute(self, "demonstrator_spot", [0.5, 0.0], "where the demonstrator "
                          "stands, x y m in the robot's torso frame (the spot in front of it)")
        declare(self, "partner_to_robot", [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], "the skeleton "
                "frame in the robot's torso frame, x y z qx qy qz qw", on_set=self._set_transform)
        self._set_transform(self.get_parameter("partner_to_robot").value)
        declare_attribute(self, "min_repetitions", 3, "fewer repetitions fail the session",
                          min_value=1, max_value=1000)
        declare_attribute(self, "max_duration", 600.0, "longest session, s", min_value=1.0,
                          max_value=7200.0)
        declare_attribute(self, "leave_gap", 2.0, "a person unseen this long mid-session has "
                          "left, s", min_value=0.05, max_value=60.0)
        declare_attribute(self, "train_timeout", 600.0, "the training process is stopped after "
                          "this, s", min_value=1.0, max_value=36000.0)
        declare_attribute(self, "summary_period", 2.0, "period of the running summary during a "
                          "session, s", min_value=0.1, max_value=60.0)
        for name, default, lo, hi, text in SEG_PARAMS:
            declare_attribute(self, f"seg_{name}", default, text, min_value=lo, max_value=hi)
        summary_topic = declare_topic(self, "summary_topic", "teach/summary", "the summary (JSON)")
        install_validation(self)
        self.library = tc.BehaviorLibrary(self.library_dir)
        os.makedirs(self.model_dir, exist_ok=True)
        self.session = None           # the SessionBuffer while recording
        self._ended = None            # Future: the recording ends
        self.busy = False             # one session or forget at a time
        self.training_pid = None
        self.received = 0
        self._carried = {}
        cb = ReentrantCallbackGroup()
        self.pub_summary = self.create_publisher(String, summary_topic, qos("reliable"))
        if self.input_type == "skeleton3d":
            self.sub = self.create_subscription(Skeleton3D, topic or HUMAN_SKELETON,
                                                self.on_skeleton, qos("sensor_data", 50))
        else:
            from visualization_msgs.msg import MarkerArray
            self.sub = self.create_subscription(MarkerArray, topic or BODY_TRACKING_DATA,
                                                self.on_markers, qos("sensor_data", 50))
        self.action = ActionServer(self, TeachBehavior, "~/teach", self.execute,
                                   goal_callback=self.on_goal, cancel_callback=lambda g: CancelResponse.ACCEPT,
                                   callback_group=cb)
        self.srv_end = self.create_service(Trigger, "~/end_session", self.on_end,
                                           callback_group=MutuallyExclusiveCallbackGroup())
        self.srv_start = self.create_service(StartTeaching, "~/start", self.on_start,
                                             callback_group=cb)
        self.srv_forget = self.create_service(ForgetBehavior, "~/forget", self.on_forget,
                                              callback_group=cb)
        self.load_client = self.create_client(LoadModel, f"{self.inference_node}/load_model",
                                              callback_group=cb)
        self.get_logger().info(f"teach: library {self.library_dir} "
                               f"({', '.join(self.library.behaviors()) or 'empty'}); bodies on "
                               f"{self.sub.topic_name}; action {self.get_fully_qualified_name()}/teach; "
                               f"swaps via {self.load_client.srv_name}")

    @staticmethod
    def _algorithms():
        from ..models import algorithm_names
        return tuple(algorithm_names())

    def _numbers(self, name, default):
        from rcl_interfaces.msg import ParameterDescriptor
        self.declare_parameter(name, default, ParameterDescriptor(
            description="rotation from the input frame to z up, 9 numbers row-major (read-only)",
            read_only=True))
        v = [float(x) for x in self.get_parameter(name).value]
        from ..body_tracking import check_rotation
        check_rotation(v)
        return v

    def _set_transform(self, value):
        from ..tf_tree import Transform, parse_transform
        self.to_robot = Transform(*parse_transform(value))

    # -- the live bodies ----------------------------------------------------------------------
    def on_skeleton(self, msg):
        self.received += 1
        if self.session is None:
            return
        try:
            P = np.array([(q.x, q.y, q.z) for q in msg.positions]).reshape(-1, 3)
            self.session.frame_id = msg.header.frame_id
            self.session.add(msg.body_id or "0", stamp_to_ns(msg.header.stamp),
                             msg.joint_names, P @ self._up.T, msg.confidences)
        except (ValueError, tc.TeachError) as exc:
            self.get_logger().warning(f"frame dropped: {exc}", throttle_duration_sec=2.0)

    def on_markers(self, msg):
        self.received += 1
        if self.session is None:
            return
        from .. import skeleton as sk
        from ..body_tracking import bodies_from_markers
        markers = [m for m in msg.markers if m.action == 0]
        if not markers:
            return
        ids = np.fromiter((m.id for m in markers), dtype=np.int64, count=len(markers))
        pos = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in markers])
        stamp = stamp_to_ns(markers[0].header.stamp)
        self.session.frame_id = markers[0].header.frame_id
        frame = {}
        for b, (P, ok) in bodies_from_markers(ids, pos).items():
            # the joints a body carries: those of its first frame (a tracker may send a subset)
            cols = self._carried.setdefault(b, np.flatnonzero(ok))
            frame[str(b)] = ([sk.K4ABT_JOINTS[j] for j in cols], P[cols] @ self._up.T,
                             ok[cols].astype(np.float64))
        try:
            self.session.add_frame(stamp, frame)
        except tc.TeachError as exc:
            self.get_logger().warning(f"frame dropped: {exc}", throttle_duration_sec=2.0)

    # -- the session --------------------------------------------------------------------------
    def on_goal(self, goal):
        try:
            tc.check_behavior_name(goal.behavior)
        except tc.TeachError as exc:
            self.get_logger().error(f"teach refused: {exc}")
            return GoalResponse.REJECT
        if self.busy:
            self.get_logger().error("teach refused: a session or a forget request is running")
            return GoalResponse.REJECT
        self.busy = True
        return GoalResponse.ACCEPT

    def on_start(self, request, response):
        """``~/start``: run the session of the action's goal without an action client; the
        feedback and the result go to the summary topic."""
        goal = TeachBehavior.Goal(**{f: getattr(request, f) for f in (
            "behavior", "replace", "demonstrator_id", "duration", "min_repetitions",
            "max_repetitions")})
        if self.on_goal(goal) != GoalResponse.ACCEPT:
            response.success = False
            response.message = ("a session or a forget request is running" if self.busy else
                                f"behaviour name {goal.behavior!r} must be 1-64 letters, digits, "
                                f"'_' or '-'")
            return response
        handle = _SummaryHandle(self, goal)
        self.executor.create_task(self.execute(handle))
        response.success = True
        response.message = (f"recording '{goal.behavior}': call ~/end_session to end it; progress "
                            f"and outcome on {self.pub_summary.topic_name}")
        return response

    def on_end(self, request, response):
        if self._ended is None or self._ended.done():
            response.success, response.message = False, "no session is recording"
        else:
            self._ended.set_result("ended by ~/end_session")
            response.success, response.message = True, "session ended"
        return response

    def _segmenter(self):
        from ..segmentation import RepetitionSegmenter
        return RepetitionSegmenter(**{(n + "_s" if n in ("smooth", "merge", "join") else n):
                                      getattr(self, f"seg_{n}") for n, *_ in SEG_PARAMS})

    def _publish_summary(self, **fields):
        self.pub_summary.publish(String(data=json.dumps(fields, sort_keys=True)))

    def _segment(self, goal, final=False):
        """Demonstrator, partner, their grid and the repetitions of the session so far."""
        buf = self.session
        demo, partner = tc.choose_demonstrator(buf, goal.demonstrator_id, self.demonstrator_spot,
                                               self.to_robot.apply)
        streams = {"demonstrator": buf.stream(demo, self.min_confidence),
                   "opponent": buf.stream(partner, self.min_confidence)}
        if final:
            tc.check_presence({"demonstrator": streams["demonstrator"],
                               "partner": streams["opponent"]}, buf.span_ns(), self.leave_gap)
        t_ns, A, B = tc.session_grid(streams["demonstrator"], streams["opponent"], 30.0)
        seg = self._segmenter().fit([A, B], [streams["demonstrator"].names,
                                             streams["opponent"].names], 30.0)
        return demo, partner, streams, t_ns, seg

    async def execute(self, goal_handle):
        goal = goal_handle.request
        result = TeachBehavior.Result()
        try:
            return await self._teach(goal_handle, goal, result)
        except tc.TeachError as exc:
            return self._fail(goal_handle, result, str(exc))
        except Exception as exc:       # any failure keeps the running model, with the reason
            return self._fail(goal_handle, result, f"{type(exc).__name__}: {exc}")
        finally:
            self.session, self._ended, self.busy = None, None, False

    def _fail(self, goal_handle, result, message):
        result.success, result.message = False, f"nothing changed: {message}"
        self.get_logger().error(f"teach: {result.message}")
        self._publish_summary(event="failed", message=result.message)
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def _feedback(self, goal_handle, phase, progress=0.0, message="", reps=None):
        fb = TeachBehavior.Feedback(phase=phase, progress=float(progress), message=message)
        if reps is not None:
            fb.repetitions = len(reps)
            fb.lengths = [float(r.length) for r in reps]
        goal_handle.publish_feedback(fb)

    async def _teach(self, goal_handle, goal, result):
        name = goal.behavior
        exists = name in self.library.behaviors()
        if exists and not goal.replace:
            raise tc.TeachError(f"behaviour '{name}' exists; send replace: true to replace it, "
                                f"or choose another name")
        min_reps = goal.min_repetitions or self.min_repetitions
        duration = min(goal.duration or self.max_duration, self.max_duration)
        self.session = tc.SessionBuffer()
        self._carried = {}
        self._ended = Future()
        t0 = time.monotonic()
        self.get_logger().info(f"teach '{name}': recording (up to {duration:g} s)")
        reps = []
        while not self._ended.done():
            if goal_handle.is_cancel_requested:
                raise tc.TeachError("the session was cancelled")
            if time.monotonic() - t0 >= duration:
                break
            await self._sleep(self.summary_period, wake=self._ended)
            if self._ended.done():
                break
            try:
                *_, seg = self._segment(goal)
                # finished repetitions only: a window still open at the end is in progress
                reps = [r for r in seg.repetitions_ if r.stop < len(seg.signal_) - 15]
            except tc.TeachError:
                reps = []
            self._feedback(goal_handle, "recording", (time.monotonic() - t0) / duration,
                           f"{len(reps)} repetitions so far", reps)
            self._publish_summary(event="recording", behavior=name, **tc.summary(reps))
            if goal.max_repetitions and len(reps) >= goal.max_repetitions:
                break
        buffer = self.session
        self.session = None                                  # recording ends here
        t_end = time.monotonic()
        self._feedback(goal_handle, "segmenting", 0.0, "finding the repetitions")
        self.session = buffer
        demo, partner, streams, t_ns, seg = self._segment(goal, final=True)
        self.session = None
        reps = seg.repetitions_
        info = tc.summary(reps)
        self.get_logger().info(f"teach '{name}': demonstrator body {demo}, partner body {partner}; "
                               f"{info['repetitions']} repetitions, lengths {info['lengths_s']} s")
        self._publish_summary(event="segmented", behavior=name, demonstrator=str(demo),
                              partner=str(partner), **info)
        result.repetitions, result.lengths = len(reps), [float(r.length) for r in reps]
        self._feedback(goal_handle, "segmenting", 1.0, json.dumps(info), reps)
        if len(reps) < min_reps:
            raise tc.TeachError(f"{len(reps)} repetitions found, fewer than the minimum "
                                f"{min_reps} (lengths {info['lengths_s']} s)")
        session = time.strftime("session_%Y%m%d_%H%M%S")
        staged = self.library.staging(name)
        await self._in_thread(lambda: tc.write_session(
            os.path.join(staged, session), name, session, streams, reps,
            [seg.windows_[k] for k in range(len(reps))], t_ns, 30.0,
            {"demonstrator_body": str(demo), "partner_body": str(partner)}))
        sets = self.library.training_sets(add={name: staged})
        report = await self._train(goal_handle, sets, name)
        msg = await self._swap(goal_handle, report["model"], name, staged)
        result.success = True
        result.model_path, result.behaviors = report["model"], list(msg.behaviors)
        cv = (f"; held-out repetitions {report['cv_rmse_cm']} cm RMSE (standing still "
              f"{report['still_rmse_cm']} cm), recognised {100 * report['cv_recognised']:.0f} %"
              if "cv_rmse_cm" in report else "")
        result.message = (f"learned '{name}' from {len(reps)} repetitions{cv}; running "
                          f"{report['model']} ({', '.join(msg.behaviors)}) "
                          f"{time.monotonic() - t_end:.1f} s after the session ended")
        self.get_logger().info(f"teach: {result.message}")
        self._publish_summary(event="learned", behavior=name,
                              seconds_after_session=round(time.monotonic() - t_end, 2),
                              **{k: v for k, v in report.items() if k not in ("success", "message")})
        goal_handle.succeed()
        return result

    async def _sleep(self, seconds, wake=None):
        """Wait ``seconds`` (or until the Future ``wake`` is done), the executor serving all
        else."""
        done = Future()
        timer = self.create_timer(seconds, lambda: done.done() or done.set_result(True))
        if wake is not None:
            wake.add_done_callback(lambda _: done.done() or done.set_result(True))
        try:
            await done
        finally:
            self.destroy_timer(timer)

    async def _in_thread(self, fn):
        """Run ``fn`` in a worker thread, the executor serving everything else meanwhile."""
        executor, done = self.executor, Future()

        def work():
            try:
                out = (fn(), None)
            except BaseException as exc:    # handed back to the coroutine
                out = (None, exc)
            try:
                executor.create_task(lambda: done.set_result(out))
            except (AttributeError, RuntimeError):
                pass
        threading.Thread(target=work, daemon=True).start()
        value, exc = await done
        if exc is not None:
            if isinstance(exc, OSError):
                raise tc.TeachError(f"cannot write the session: {exc}")
            raise exc
        return value

    async def _train(self, handle, sets, behavior):
        """Retrain in a separate process (a crash there cannot take this node down)."""
        out = os.path.join(self.model_dir, time.strftime("library_%Y%m%d_%H%M%S.npz"))
        cmd = [sys.executable, "-m", "interaction_learning.teaching", "--out", out,
               "--algorithm", self.algorithm, "--rate", str(self.rate),
               "--params", self.algorithm_params]
        cmd += [f"--set={b}={f}" for b, f in sets.items()]
        if behavior:
            cmd += ["--behavior", behavior]

        def run():
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            self.training_pid = proc.pid
            timer = threading.Timer(self.train_timeout, proc.kill)
            timer.start()
            res = None
            try:
                for line in proc.stdout:
                    kind, _, body = line.partition(" ")
                    try:
                        fields = json.loads(body)
                    except ValueError:
                        continue
                    if kind == "PROGRESS" and handle is not None:
                        self._feedback(handle, fields.get("phase", "training"),
                                       fields.get("progress", 0.0), fields.get("message", ""))
                    elif kind == "RESULT":
                        res = fields
                err = proc.stderr.read()
                code = proc.wait()
            finally:
                timer.cancel()
                self.training_pid = None
            if res is None:
                tail = " ".join(err.strip().splitlines()[-2:])[-300:]
                raise tc.TeachError(f"the training process failed (exit code {code}"
                                    f"{': ' + tail if tail else ''})")
            return res
        res = await self._in_thread(run)
        if not res.get("success"):
            raise tc.TeachError(res.get("message", "training failed"))
        return res

    async def _swap(self, handle, model, behavior, staged, forget=False):
        """Commit the library change, ask ~/load_model to run ``model``; roll back on refusal."""
        if handle is not None:
            self._feedback(handle, "swapping", 0.0, f"loading {model} into {self.load_client.srv_name}")
        if not self.load_client.wait_for_service(timeout_sec=0.0):
            await self._sleep(0.5)
            if not self.load_client.service_is_ready():
                os.remove(model)
                raise tc.TeachError(f"{self.load_client.srv_name} is not available (is "
                                    f"interaction_inference running?)")
        old = self.library.commit(behavior, None if forget else staged)
        try:
            response = await self.load_client.call_async(LoadModel.Request(path=model))
        except Exception:
            response = None
        if response is None or not response.success:
            self.library.rollback(behavior, old, None if forget else staged)
            if os.path.exists(model):
                os.remove(model)
            raise tc.TeachError("interaction_inference refused the new model, it keeps the "
                                f"running one: {response.message if response else 'no answer'}")
        self.library.purge()
        return response

    async def on_forget(self, request, response):
        name = request.behavior
        try:
            if self.busy:
                raise tc.TeachError("a session or a forget request is running")
            self.busy = True
            try:
                if name not in self.library.behaviors():
                    raise tc.TeachError(f"no taught behaviour '{name}' (taught: "
                                        f"{', '.join(self.library.behaviors()) or 'none'})")
                sets = self.library.training_sets(drop=(name,))
                report = await self._train(None, sets, None)
                msg = await self._swap(None, report["model"], name, None, forget=True)
            finally:
                self.busy = False
        except tc.TeachError as exc:
            response.success, response.message = False, f"nothing changed: {exc}"
            self.get_logger().error(f"forget: {response.message}")
            return response
        response.success = True
        response.model_path, response.behaviors = report["model"], list(msg.behaviors)
        response.message = f"forgot '{name}'; running {report['model']}"
        self.get_logger().info(f"forget: {response.message}")
        self._publish_summary(event="forgot", behavior=name, model=report["model"])
        return response


class _SummaryHandle:
    """The action goal handle's part the session uses, for a session started by ``~/start``:
    feedback goes to the summary topic, there is no cancel, the outcome is in the summary."""

    is_cancel_requested = False

    def __init__(self, node, goal):
        self.node, self.request = node, goal

    def publish_feedback(self, fb):
        self.node._publish_summary(event="feedback", behavior=self.request.behavior,
                                   phase=fb.phase, repetitions=fb.repetitions,
                                   lengths_s=[round(v, 2) for v in fb.lengths],
                                   progress=round(fb.progress, 3), message=fb.message)

    def succeed(self):
        pass

    abort = canceled = succeed


def main(args=None):
    return run_node(TeachNode, args)


if __name__ == "__main__":
    sys.exit(main())
