"""nao_sim: a MuJoCo-simulated NAO H25 that robot software drives like the real robot.

usage: ros2 run nao_sim_bridge nao_sim [--ros-args -p name:=value ...]

Subscribes  command_topic     (sensor_msgs/JointState, NAO names, default nao/joint_commands)
            trajectory_topic  (trajectory_msgs/JointTrajectory, default nao/joint_trajectory;
                               the last point is taken as the position command)
Publishes   state_topic       (sensor_msgs/JointState: positions, velocities, efforts,
                               default nao/joint_states) at publish_rate
            odom_topic        (nav_msgs/Odometry: the torso's pose and twist in the world, frame
                               "world", floating base only; default nao/odom) with each state
            tf, tf_static     (tf2_msgs/TFMessage, if publish_tf: world -> torso and every link
                               of the URDF, as robot_state_publisher would; relative names, so
                               /tf and /tf_static without a namespace)
            /clock            (rosgraph_msgs/Clock, sim time, if publish_clock)
Services    ~/reset           (std_srvs/Trigger): back to the home keyframe
            ~/snapshot        (std_srvs/Trigger): write a PNG of the robot to snapshot_dir (a new
                              numbered file: never overwrites one, never follows a symlink)
Parameters  floating (true: standing on the floor; false: torso fixed; a change rebuilds the
            simulation at the home keyframe), timestep (s, 0.002), command_interpolation (s: each
            command is reached by a linear ramp over this time, with velocity feed-forward, like
            NAO's motor boards; 0: a step), realtime (true: paced by the wall clock; false: as fast
            as possible), publish_rate (Hz, 50), publish_clock, publish_tf, steps_per_tick (when
            not realtime), snapshot_dir, snapshot_width, snapshot_height, warn_period: all take
            effect when set at run time; read-only: gravity_compensation (upper-body gravity
            feed-forward on the servos) and the *_topic names (remap the topics instead)
Topic names are relative: they resolve in the node's namespace (`-r __ns:=/robot1`).

interface (read-only): ``sim`` (default) as above; ``naoqi`` speaks naoqi_driver2's interface, so
one launch drives the real NAO or this simulator (doc/real_nao.md):
  Subscribes  command_topic (naoqi_bridge_msgs/JointAnglesWithSpeed, default joint_angles) with
              ALMotion.setAngles semantics: each joint named moves towards its target at
              speed x its velocity limit (nao_retarget.naoqi.SetAngles; the URDF's limits), a
              new message replaces the target and speed of the joints it names; relative != 0
              adds the angles to the current setpoints (changeAngles); RHipYawPitch follows
              LHipYawPitch (one motor). No trajectory_topic.
  Publishes   state_topic (sensor_msgs/JointState, default joint_states) as above.
  command_interpolation does not apply (the speed field sets the motion).
Frames: `world` (floor at z = 0, the robot starts facing +x) -> `torso` -> the URDF links.

Commands for unknown joints or with NaN are rejected, out-of-range values clamped, each with a
throttled warning; position actuators with bounded force keep the simulation stable whatever
is commanded. Render headless with MUJOCO_GL=egl.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import os
import re
import sys
import time

from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from interaction_ros import topics
from interaction_ros.node import (LeanNode, declare, declare_attribute, declare_topic,
                                  install_validation, run_node, warn_throttled)
from interaction_ros.stamps import seconds_to_stamp

from nao_retarget import nao_model as nm

from nao_retarget import naoqi as nq

from ..sim import NaoSim

try:        # a standard ROS 2 install has tf2_msgs; a bare PyPI rclpy may not
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None

WORLD_FRAME = "world"


_SNAPSHOT = re.compile(r"^nao_(\d+)\.png$")


class NaoSimNode(LeanNode):
    """nao_sim node (see module docstring)."""

    node_name = "nao_sim"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        self.interface = declare(self, "interface", "sim", "command interface: sim (JointState / "
                                 "JointTrajectory) or naoqi (naoqi_driver2's JointAnglesWithSpeed, "
                                 "setAngles semantics)", choices=("sim", "naoqi"), read_only=True)
        naoqi = self.interface == "naoqi"
        self.floating = declare(self, "floating", True, "floating base on the floor (false: fixed torso)",
                                on_set=lambda v: self._build_sim(floating=v))
        self.timestep = declare(self, "timestep", 0.002, "physics timestep, s", min_value=1e-5,
                                max_value=0.05, on_set=self._set_timestep)
        self.realtime = declare(self, "realtime", True, "pace the physics by the wall clock",
                                on_set=self._set_realtime)
        rate = declare(self, "publish_rate", 50.0, "joint state rate, Hz", min_value=1.0, max_value=2000.0,
                       on_set=self._set_publish_rate)
        self.publish_clock = declare(self, "publish_clock", False, "publish /clock with the sim time",
                                     on_set=self._set_publish_clock)
        self.publish_tf = declare(self, "publish_tf", True, "publish tf / tf_static of the robot's links",
                                  on_set=self._set_publish_tf)
        declare_attribute(self, "steps_per_tick", 10, "physics steps per tick when not realtime",
                          min_value=1, max_value=100000)
        cmd = declare_topic(self, "command_topic", topics.NAOQI_JOINT_ANGLES if naoqi else topics.NAO_JOINT_COMMANDS,
                            "command input (JointState; interface naoqi: JointAnglesWithSpeed)")
        traj = declare_topic(self, "trajectory_topic", topics.NAO_JOINT_TRAJECTORY, "JointTrajectory input")
        state = declare_topic(self, "state_topic", topics.NAOQI_JOINT_STATES if naoqi else topics.NAO_JOINT_STATES,
                              "JointState output")
        self.snapshot_dir = declare(self, "snapshot_dir", "nao_snapshots", "folder for snapshot PNGs",
                                    on_set=self._set_snapshot_dir)
        declare_attribute(self, "snapshot_width", 640, "snapshot width, px", attr="snap_w",
                          min_value=16, max_value=4096)
        declare_attribute(self, "snapshot_height", 480, "snapshot height, px", attr="snap_h",
                          min_value=16, max_value=4096)
        declare_attribute(self, "warn_period", 2.0, "warning throttle, s", min_value=0.0, max_value=3600.0)
        declare_attribute(self, "command_interpolation", 0.1, "ramp time to each new command, s (0: step)",
                          attr="interpolation", min_value=0.0, max_value=2.0)
        self.gravity = declare(self, "gravity_compensation", True, "upper-body gravity feed-forward",
                               read_only=True)
        self._odom_topic = declare_topic(self, "odom_topic", topics.NAO_ODOM,
                                         "Odometry output (torso in the world)")
        install_validation(self)
        self.sim = None
        self.pub_odom = None
        self._build_sim()
        self.commands = 0
        self.rejected = 0
        self.snapshots = 0
        self.pub = self.create_publisher(JointState, state, 10)
        self.pub_clock = self.pub_tf = self.pub_tf_static = None
        self._set_publish_clock(self.publish_clock)
        self._set_publish_tf(self.publish_tf)
        self.set_angles = None        # naoqi: the setAngles targets and rates (first command)
        if naoqi:
            self.sub_cmd = self.create_subscription(nq.joint_angles_type(), cmd, self.on_joint_angles, 10)
            self.sub_traj = None
        else:
            self.sub_cmd = self.create_subscription(JointState, cmd, self.on_command, 10)
            self.sub_traj = self.create_subscription(JointTrajectory, traj, self.on_trajectory, 10)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(Trigger, "~/snapshot", self.on_snapshot)
        self.timer = None
        self._set_publish_rate(rate)
        self.get_logger().info(
            f"NAO simulated ({'floating' if self.floating else 'fixed torso'}, dt={self.timestep:g} s, "
            f"{'real time' if self.realtime else 'as fast as possible'}); {self.sub_cmd.topic_name}"
            + (f", {self.sub_traj.topic_name}" if self.sub_traj else " (setAngles)")
            + f" -> {self.pub.topic_name}"
            + (f", {self.pub_tf.topic_name}, {self.pub_tf_static.topic_name}" if self.pub_tf else ""))

    # -- run-time parameter changes -------------------------------------------------------------
    def _build_sim(self, floating=None):
        floating = self.floating if floating is None else floating
        sim = NaoSim(floating=floating, timestep=self.timestep, gravity_compensation=self.gravity)
        old, self.sim, self.floating = self.sim, sim, floating
        # The torso's odometry exists for a floating base only.
        if floating and self.pub_odom is None:
            self.pub_odom = self.create_publisher(Odometry, self._odom_topic, 10)
        elif not floating and self.pub_odom is not None:
            self.destroy_publisher(self.pub_odom)
            self.pub_odom = None
        self.set_angles = None        # naoqi: setAngles state, from the (new) sim's setpoints
        if old is not None:
            old.close()
            self.get_logger().info(f"simulation rebuilt ({'floating' if floating else 'fixed torso'}), "
                                   "at the home keyframe")
            if self.pub_tf_static is not None:
                self._publish_tf_static()
        self._wall0, self._sim0 = time.monotonic(), self.sim.time

    def _set_timestep(self, value):
        self.sim.model.opt.timestep = value
        self.timestep = value

    def _set_realtime(self, value):
        self.realtime = value
        self._wall0, self._sim0 = time.monotonic(), self.sim.time

    def _set_publish_rate(self, rate):
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self.timer = self.create_timer(1.0 / rate, self.tick)

    def _set_publish_clock(self, on):
        if on and self.pub_clock is None:
            self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        elif not on and self.pub_clock is not None:
            self.destroy_publisher(self.pub_clock)
            self.pub_clock = None
        self.publish_clock = on

    def _set_publish_tf(self, on):
        if on and TFMessage is None:
            if not getattr(self, "_said_no_tf", False):
                self.get_logger().warning("tf2_msgs is not installed: no tf / tf_static (the robot "
                                          "runs on; a standard ROS 2 install has tf2_msgs)")
                self._said_no_tf = True
        elif on and self.pub_tf is None:
            self.pub_tf = self.create_publisher(TFMessage, topics.TF, 100)
            self.pub_tf_static = self.create_publisher(
                TFMessage, topics.TF_STATIC, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                                   reliability=ReliabilityPolicy.RELIABLE))
            self._publish_tf_static()
        elif not on and self.pub_tf is not None:
            self.destroy_publisher(self.pub_tf)
            self.destroy_publisher(self.pub_tf_static)
            self.pub_tf = self.pub_tf_static = None
        self.publish_tf = on

    def _set_snapshot_dir(self, value):
        if not value:
            raise ValueError("snapshot_dir must name a folder")
        self.snapshot_dir = value

    # -- tf -------------------------------------------------------------------------------------
    @staticmethod
    def _transform(stamp, parent, child, xyz, quat):
        t = TransformStamped()
        t.header.stamp = stamp
        t.header.frame_id = parent
        t.child_frame_id = child
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = map(float, xyz)
        (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
         t.transform.rotation.w) = map(float, quat)
        return t

    def _publish_tf_static(self):
        """The URDF's fixed frames (grippers, soles, gaze, IMU), latched."""
        stamp = self.get_clock().now().to_msg()
        self.pub_tf_static.publish(TFMessage(transforms=[
            self._transform(stamp, parent, name, xyz, (0.0, 0.0, 0.0, 1.0))
            for name, (parent, xyz) in nm.FRAMES.items()]))

    def _publish_tf(self, stamp):
        parents, children, xyz, quat = self.sim.link_transforms()
        base_xyz, base_quat = self.sim.base_pose()
        transforms = [self._transform(stamp, WORLD_FRAME, "torso", base_xyz, base_quat)]
        transforms += [self._transform(stamp, p, c, t, r)
                       for p, c, t, r in zip(parents, children, xyz.tolist(), quat.tolist())]
        self.pub_tf.publish(TFMessage(transforms=transforms))

    def _apply(self, names, positions, where):
        if len(names) != len(positions):
            self.rejected += 1
            warn_throttled(self, where, self.warn_period,
                           f"{where}: {len(names)} names but {len(positions)} positions")
            return
        rep = self.sim.set_command(names, positions, duration=self.interpolation)
        self.commands += 1
        if not rep.ok:
            self.rejected += int(bool(rep.unknown or rep.non_finite))
            warn_throttled(self, where, self.warn_period, f"{where}: {rep}")

    def _setangles_start(self):
        """setAngles state from the simulator's current setpoints (first command, after a reset)."""
        names = sorted(self.sim.actuated, key=self.sim.act_index.get)
        sp = self.sim.setpoint()
        return nq.SetAngles(names, sp[[self.sim.act_index[n] for n in names]])

    def on_joint_angles(self, msg):
        if self.set_angles is None:
            self.set_angles = self._setangles_start()
        names, angles = list(msg.joint_names), list(msg.joint_angles)
        bad = self.set_angles.command(names, angles, float(msg.speed), int(msg.relative))
        self.commands += 1
        if bad:
            self.rejected += 1
            warn_throttled(self, "command", self.warn_period,
                           f"joint_angles: rejected {bad[:4]} (unknown joint, non-finite angle, "
                           f"{len(names)} names vs {len(angles)} angles, or speed {msg.speed:g} "
                           f"outside (0, 1])")

    def on_command(self, msg: JointState):
        self._apply(list(msg.name), list(msg.position), "command")

    def on_trajectory(self, msg: JointTrajectory):
        if msg.points:
            self._apply(list(msg.joint_names), list(msg.points[-1].positions), "trajectory")

    def tick(self):
        if self.realtime:
            due = self._sim0 + (time.monotonic() - self._wall0)
            n = int((due - self.sim.time) / self.sim.model.opt.timestep)
            n = min(max(n, 0), 10000)      # never a runaway catch-up after a stall
        else:
            n = self.steps_per_tick
        if self.set_angles is not None and n > 0:
            d = n * self.sim.model.opt.timestep
            self.sim.set_command(self.set_angles.names, self.set_angles.step(d), duration=d)
        self.sim.step(n)
        if not self.sim.stable():
            self.get_logger().error("simulation became unstable: resetting to the home keyframe")
            self.sim.reset()
            self.set_angles = None
            self._wall0, self._sim0 = time.monotonic(), self.sim.time
        self.publish_state()

    def publish_state(self):
        q, v, e = self.sim.joint_state()
        msg = JointState()
        msg.header.stamp = self._sim_stamp() if self.publish_clock else self.get_clock().now().to_msg()
        msg.name = self.sim.joint_names
        msg.position, msg.velocity, msg.effort = q.tolist(), v.tolist(), e.tolist()
        self.pub.publish(msg)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=self._sim_stamp()))
        if self.pub_tf is not None:
            self._publish_tf(msg.header.stamp)
        if self.pub_odom is not None:
            d = self.sim.data
            od = Odometry()
            od.header.stamp = msg.header.stamp
            od.header.frame_id, od.child_frame_id = "world", "torso"
            p, o = od.pose.pose.position, od.pose.pose.orientation
            p.x, p.y, p.z = (float(x) for x in d.qpos[:3])
            o.w, o.x, o.y, o.z = (float(x) for x in d.qpos[3:7])
            lin, ang = od.twist.twist.linear, od.twist.twist.angular
            lin.x, lin.y, lin.z = (float(x) for x in d.qvel[:3])
            ang.x, ang.y, ang.z = (float(x) for x in d.qvel[3:6])
            self.pub_odom.publish(od)

    def _sim_stamp(self):
        return seconds_to_stamp(self.sim.time, type(JointState().header.stamp))


    def on_reset(self, request, response):
        self.sim.reset()
        self.set_angles = None
        self._wall0, self._sim0 = time.monotonic(), self.sim.time
        response.success, response.message = True, "reset to the home keyframe"
        return response

    def on_snapshot(self, request, response):
        try:
            from PIL import Image
            from interaction_ros.files import create_new_file
            os.makedirs(self.snapshot_dir, exist_ok=True)
            image = Image.fromarray(self.sim.render(self.snap_w, self.snap_h))
            # Never overwrite an earlier snapshot (also one from before a restart) and never
            # write through a symbolic link: a new file with the next free number.
            taken = [int(m.group(1)) for m in map(_SNAPSHOT.match, os.listdir(self.snapshot_dir)) if m]
            k = max(taken, default=-1) + 1
            for k in range(k, k + 1000):
                path = os.path.join(self.snapshot_dir, f"nao_{k:04d}.png")
                try:
                    with create_new_file(path) as f:
                        image.save(f, format="PNG")
                    break
                except FileExistsError:
                    continue
            else:
                raise FileExistsError(f"no free snapshot name in {self.snapshot_dir}")
            self.snapshots += 1
            response.success, response.message = True, os.path.abspath(path)
        except Exception as exc:     # rendering needs an OpenGL context (MUJOCO_GL=egl)
            response.success, response.message = False, f"snapshot failed: {type(exc).__name__}: {exc}"
        return response

    def destroy_node(self):
        self.sim.close()
        return super().destroy_node()


def main(args=None):
    return run_node(NaoSimNode, args)


if __name__ == "__main__":
    sys.exit(main())
