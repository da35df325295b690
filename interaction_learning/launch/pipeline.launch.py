"""The whole online pipeline under one namespace:

    skeleton_ingest -> interaction_inference -> retarget -> nao_sim   (+ interaction_markers,
    optionally bag_replay feeding human/joint_states)

    ros2 launch interaction_learning pipeline.launch.py model:=/path/to/model.npz namespace:=/robot1

Arguments (`ros2 launch interaction_learning pipeline.launch.py --show-args`):
  model          model library written by `train` (required)
  algorithm      expected algorithm of the file ('' = whatever it holds)
  namespace      namespace of every node and topic ('' = none), e.g. /robot1
  use_sim_time   true: every node follows /clock (give a bag: bag_replay publishes it with --clock)
  sim            true: start the simulated NAO (nao_sim); false: drive a real robot's driver
  floating       true: the simulated NAO stands on the floor; false: torso fixed in the air
  bag            a demonstration bag to replay into <namespace>/human/joint_states ('' = none)
  bag_loop       true: replay the bag in a loop (stamps shifted by the bag's duration each loop)
  markers        true: start interaction_markers (partner and response skeletons)
  lookahead      interaction_inference's lookahead: seconds, or auto (delay_monitor's budget)
  delay_monitor  true: start delay_monitor (interaction/delay_budget; needed by lookahead:=auto)
  params_file    the nodes' parameter file (default: this package's config/pipeline.yaml)

All topic names are relative, so the graph moves with the namespace: <ns>/human/joint_states,
<ns>/interaction/{observed,response,behaviors,markers}, <ns>/nao/{joint_commands,joint_states},
<ns>/robot_description, <ns>/tf, <ns>/tf_static (without a namespace: /tf and /tf_static).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, PushRosNamespace

_TRUE = ("true", "1", "yes", "on")


def _nodes(context):
    cfg = {k: LaunchConfiguration(k).perform(context) for k in (
        "model", "algorithm", "namespace", "use_sim_time", "sim", "floating", "bag", "bag_loop",
        "markers", "params_file", "lookahead", "delay_monitor")}
    if not cfg["model"]:
        raise RuntimeError("pipeline.launch.py: the argument model:=/path/to/model.npz is required")
    sim_time = cfg["use_sim_time"].lower() in _TRUE
    common = [cfg["params_file"], {"use_sim_time": sim_time}]
    la = cfg["lookahead"].strip().lower()
    try:
        lookahead = {"lookahead_mode": "auto"} if la == "auto" else {"lookahead": float(la or 0.0)}
    except ValueError:
        raise RuntimeError(f"pipeline.launch.py: lookahead:={cfg['lookahead']!r} must be seconds or auto") from None
    actions = [
        Node(package="interaction_learning", executable="skeleton_ingest", name="skeleton_ingest",
             parameters=[*common, {"model": cfg["model"]}], output="screen"),
        Node(package="interaction_learning", executable="interaction_inference",
             name="interaction_inference", output="screen",
             parameters=[*common, {"model": cfg["model"], "algorithm": cfg["algorithm"], **lookahead}]),
        Node(package="interaction_learning", executable="delay_monitor", name="delay_monitor",
             parameters=common, output="screen", condition=IfCondition(cfg["delay_monitor"])),
        Node(package="nao_retarget", executable="retarget", name="retarget", output="screen",
             parameters=[*common, {"balance": cfg["floating"].lower() in _TRUE}]),
        Node(package="nao_sim_bridge", executable="nao_sim", name="nao_sim", output="screen",
             parameters=[*common, {"floating": cfg["floating"].lower() in _TRUE}],
             condition=IfCondition(cfg["sim"])),
        Node(package="interaction_learning", executable="interaction_markers",
             name="interaction_markers", parameters=common, output="screen",
             condition=IfCondition(cfg["markers"])),
    ]
    if cfg["bag"]:
        args = [os.path.abspath(cfg["bag"]), "--topics", "/human/joint_states",
                "--wait-for-subscribers", "20"]
        if sim_time:
            args.append("--clock")
        if cfg["bag_loop"].lower() in _TRUE:
            args.append("--loop")
        actions.append(Node(package="interaction_learning", executable="bag_replay", name="bag_replay",
                            arguments=args, output="screen"))
    ns = cfg["namespace"].strip()
    return [GroupAction([PushRosNamespace(ns), *actions]) if ns else GroupAction(actions)]


def generate_launch_description():
    share = get_package_share_directory("interaction_learning")
    args = [
        ("model", "", "model library file written by `train` (required)"),
        ("algorithm", "", "expected algorithm of the model file ('' = whatever it holds)"),
        ("namespace", "", "namespace of every node and topic, e.g. /robot1"),
        ("use_sim_time", "false", "follow /clock (with bag: bag_replay publishes it)"),
        ("sim", "true", "start the MuJoCo-simulated NAO (nao_sim)"),
        ("floating", "true", "simulated NAO on the floor (false: torso fixed)"),
        ("bag", "", "demonstration bag to replay into human/joint_states"),
        ("bag_loop", "false", "replay the bag in a loop"),
        ("markers", "true", "publish partner and response skeleton markers"),
        ("lookahead", "0", "interaction_inference's lookahead: seconds or auto"),
        ("delay_monitor", "true", "start delay_monitor (the delay budget; lookahead:=auto needs it)"),
        ("params_file", os.path.join(share, "config", "pipeline.yaml"), "the nodes' parameter file"),
    ]
    return LaunchDescription([DeclareLaunchArgument(n, default_value=d, description=h) for n, d, h in args]
                             + [OpaqueFunction(function=_nodes)])
