"""nao_sim: a MuJoCo-simulated NAO H25 that robot software drives like the real robot.

usage: ros2 run nao_sim_bridge nao_sim [--ros-args -p name:=value ...]

Subscribes  ~command_topic     (sensor_msgs/JointState, NAO names, default nao/joint_commands)
            ~trajectory_topic  (trajectory_msgs/JointTrajectory, default nao/joint_trajectory;
                                the last point is taken as the position command)
Publishes   ~state_topic       (sensor_msgs/JointState: positions, velocities, efforts,
                                default nao/joint_states) at publish_rate
            ~odom_topic        (nav_msgs/Odometry: the torso's pose and twist in the world, frame
                                "world", floating base only; default nao/odom) with each state
            /clock             (rosgraph_msgs/Clock, sim time, if publish_clock)
Services    ~/reset            (std_srvs/Trigger): back to the home keyframe
            ~/snapshot         (std_srvs/Trigger): write a PNG of the robot to snapshot_dir (a new
                               numbered file: never overwrites one, never follows a symlink)
Parameters  floating (true: standing on the floor; false: torso fixed), timestep (s, 0.002),
            command_interpolation (s: each command is reached by a linear ramp over this time,
            with velocity feed-forward, like NAO's motor boards; 0: a step), gravity_compensation
            (upper-body gravity feed-forward on the servos),
            realtime (true: paced by the wall clock; false: as fast as possible), publish_rate
            (Hz, 50), publish_clock, steps_per_tick (when not realtime), snapshot_dir,
            snapshot_width, snapshot_height, warn_period

Commands for unknown joints or with NaN are rejected, out-of-range values clamped, each with a
throttled warning; position actuators with bounded force keep the simulation stable whatever
is commanded. Render headless with MUJOCO_GL=egl.
"""
from __future__ import annotations

from interaction_learning import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import os
import re
import sys
import time

from rclpy.node import Node
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from interaction_learning import contract as rt
from interaction_learning.nodes.common import declare, install_validation, run_node

from ..sim import NaoSim


_SNAPSHOT = re.compile(r"^nao_(\d+)\.png$")


class NaoSimNode(Node):
    """nao_sim node (see module docstring)."""

    node_name = "nao_sim"

    def __init__(self, **kwargs):
        super().__init__(self.node_name, **kwargs)
        floating = declare(self, "floating", True, "floating base on the floor (false: fixed torso)")
        timestep = declare(self, "timestep", 0.002, "physics timestep, s", min_value=1e-5, max_value=0.05)
        self.realtime = declare(self, "realtime", True, "pace the physics by the wall clock")
        rate = declare(self, "publish_rate", 50.0, "joint state rate, Hz", min_value=1.0, max_value=2000.0)
        self.publish_clock = declare(self, "publish_clock", False, "publish /clock with the sim time")
        self.steps_per_tick = declare(self, "steps_per_tick", 10, "physics steps per tick when not realtime",
                                      min_value=1, max_value=100000)
        cmd = declare(self, "command_topic", rt.NAO_JOINT_COMMANDS, "JointState command input")
        traj = declare(self, "trajectory_topic", rt.NAO_JOINT_TRAJECTORY, "JointTrajectory input")
        state = declare(self, "state_topic", rt.NAO_JOINT_STATES, "JointState output")
        self.snapshot_dir = declare(self, "snapshot_dir", "nao_snapshots", "folder for snapshot PNGs")
        self.snap_w = declare(self, "snapshot_width", 640, "snapshot width, px", min_value=16, max_value=4096)
        self.snap_h = declare(self, "snapshot_height", 480, "snapshot height, px", min_value=16, max_value=4096)
        self.warn_period = declare(self, "warn_period", 2.0, "warning throttle, s", min_value=0.0, max_value=3600.0)
        self.interpolation = declare(self, "command_interpolation", 0.1,
                                     "ramp time to each new command, s (0: step)", min_value=0.0, max_value=2.0)
        gravity = declare(self, "gravity_compensation", True, "upper-body gravity feed-forward",
                          read_only=True)
        odom = declare(self, "odom_topic", rt.NAO_ODOM, "Odometry output (torso in the world)")
        install_validation(self, self._on_params)
        self.sim = NaoSim(floating=floating, timestep=timestep, gravity_compensation=gravity)
        self.commands = 0
        self.rejected = 0
        self.snapshots = 0
        self.pub = self.create_publisher(JointState, state, 10)
        self.pub_odom = self.create_publisher(Odometry, odom, 10) if floating else None
        self.pub_clock = self.create_publisher(Clock, "/clock", 10) if self.publish_clock else None
        self.create_subscription(JointState, cmd, self.on_command, 10)
        self.create_subscription(JointTrajectory, traj, self.on_trajectory, 10)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(Trigger, "~/snapshot", self.on_snapshot)
        self._wall0 = time.monotonic()
        self._sim0 = self.sim.time
        self.timer = self.create_timer(1.0 / rate, self.tick)
        self.get_logger().info(f"NAO simulated ({'floating' if floating else 'fixed torso'}, "
                               f"dt={timestep:g} s, {'real time' if self.realtime else 'as fast as possible'})")

    def _apply(self, names, positions, where):
        if len(names) != len(positions):
            self.rejected += 1
            self.get_logger().warning(f"{where}: {len(names)} names but {len(positions)} positions",
                                      throttle_duration_sec=self.warn_period)
            return
        rep = self.sim.set_command(names, positions, duration=self.interpolation)
        self.commands += 1
        if not rep.ok:
            self.rejected += int(bool(rep.unknown or rep.non_finite))
            self.get_logger().warning(f"{where}: {rep}", throttle_duration_sec=self.warn_period)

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
        self.sim.step(n)
        if not self.sim.stable():
            self.get_logger().error("simulation became unstable: resetting to the home keyframe")
            self.sim.reset()
            self._wall0, self._sim0 = time.monotonic(), self.sim.time
        self.publish_state()

    def publish_state(self):
        q, v, e = self.sim.joint_state()
        msg = JointState()
        msg.header.stamp = self._sim_stamp() if self.publish_clock else self.get_clock().now().to_msg()
        msg.name = self.sim.joint_names
        msg.position, msg.velocity, msg.effort = q.tolist(), v.tolist(), e.tolist()
        self.pub.publish(msg)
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
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=self._sim_stamp()))

    def _sim_stamp(self):
        return rt.seconds_to_stamp(self.sim.time, type(JointState().header.stamp))

    def _on_params(self, params):
        from rcl_interfaces.msg import SetParametersResult
        for p in params:
            if p.name == "command_interpolation":
                self.interpolation = float(p.value)
        return SetParametersResult(successful=True)

    def on_reset(self, request, response):
        self.sim.reset()
        self._wall0, self._sim0 = time.monotonic(), self.sim.time
        response.success, response.message = True, "reset to the home keyframe"
        return response

    def on_snapshot(self, request, response):
        try:
            from PIL import Image
            from interaction_learning.atomic import create_new_file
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
