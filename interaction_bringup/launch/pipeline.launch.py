"""The whole online pipeline under one namespace (this package's launch file):

    skeleton_ingest -> interaction_inference -> retarget -> nao_sim   (+ interaction_markers,
    optionally bag_replay feeding human/joint_states)

    ros2 launch interaction_bringup pipeline.launch.py model:=/path/to/model.npz namespace:=/robot1

Arguments (`ros2 launch interaction_bringup pipeline.launch.py --show-args`):
  model          model library written by `train` (required)
  algorithm      expected algorithm of the file ('' = whatever it holds)
  namespace      namespace of every node and topic ('' = none), e.g. /robot1
  use_sim_time   true: every node follows /clock (give a bag: bag_replay publishes it with --clock)
  robot          sim: JointState commands on nao/joint_commands (nao_sim's interface);
                 naoqi: NAO's own driver, naoqi_driver2 (JointAnglesWithSpeed on joint_angles, the
                 robot's joint_states and /diagnostics read back; doc/real_nao.md)
  sim            start the simulated NAO (nao_sim, speaking the robot interface); default: true
                 for robot:=sim, false for robot:=naoqi (sim:=true robot:=naoqi: the naoqi path
                 end to end on the simulator)
  respawn        true: a pipeline node that dies is started again after respawn_delay seconds
  respawn_delay  seconds before a dead node is started again (0.1)
  floating       true: the simulated NAO stands on the floor; false: torso fixed in the air
  bag            a demonstration bag to replay into <namespace>/human/joint_states ('' = none)
  bag_loop       true: replay the bag in a loop (stamps shifted by the bag's duration each loop)
  markers        true: start interaction_markers (partner and response skeletons)
  lookahead      interaction_inference's lookahead: seconds, or auto (delay_monitor's budget)
  lead           retarget's lead (s): head and arm commands ahead of the IK posture by its
                 velocity x lead, against the servos' lag; auto (default) = 0.15 s for
                 robot:=sim (the simulated servos, doc/anticipation.md), 0 for robot:=naoqi
                 (measure your robot's first: delay_monitor's tracking lag)
  delay_monitor  true: start delay_monitor (interaction/delay_budget; needed by lookahead:=auto)
  params_file    the nodes' parameter file (default: this package's config/pipeline.yaml)
  dds_profile    Fast DDS profile file given to the nodes (FASTRTPS_DEFAULT_PROFILES_FILE):
                 auto (default) = this package's config/fastdds_discovery.xml (participants
                 re-announce every 0.5 s, so a respawned node finds its peers within about
                 0.5 s), unless the environment already names a profile file or another RMW is
                 selected; none = Fast DDS's own defaults; or a path
  partner_to_robot  the partner skeleton's frame in NAO's torso frame, "x y z qx qy qz qw"
                 ('' = the parameter file's): one value for skeleton_ingest (a contact model's
                 partner-relative channels) and retarget (its contact override)
  partner_frame  the skeleton's tf frame: both nodes look the transform up on /tf instead
                 ('' = the static partner_to_robot)
  input_type     skeleton_ingest's input: joint_state | azure_kinect | skeleton3d | ros4hri
                 ('' = the parameter file's, joint_state); skeleton3d reads <ns>/human/skeleton, the
                 topic retarget's contact override reads the partner's hand from; ros4hri reads
                 /humans/bodies/tracked and the bodies' tf frames (hri_body_detect, hri_fullbody;
                 doc/ros4hri.md)
  body_selection whom skeleton_ingest answers among several people: nearest | engaged (ros4hri
                 persons) | fixed ('' = the parameter file's, nearest)
  reference_frame  input_type ros4hri: the tf frame the bodies are read in ('' = torso)
  contact_radius retarget's contact override radius, m ('' = the parameter file's, 0 = off): the hand
                 target meets the partner's hand (doc/contact.md)
  contact_source what sets the contact weight: geometric or model (the contact model's
                 p(contact) on <ns>/interaction/contact) ('' = the parameter file's, geometric)
  teach          true: start the teach node (action <ns>/teach/teach, doc/teach.md): it records
                 the two people on teach_topic and swaps newly taught models into
                 interaction_inference
  teach_topic    the topic of every tracked body's Skeleton3D for teach (tracker/bodies)
  library_dir    teach's folder of taught behaviours ('' = ~/.ros/interaction_learning/taught)

All topic names are relative, so the graph moves with the namespace: <ns>/human/joint_states,
<ns>/interaction/{observed,response,behaviors,markers}, <ns>/nao/{joint_commands,joint_states},
<ns>/robot_description, <ns>/tf, <ns>/tf_static (without a namespace: /tf and /tf_static);
robot:=naoqi: <ns>/joint_angles and <ns>/joint_states instead of nao/joint_commands and
nao/joint_states (naoqi_driver2's names: start the driver in the same namespace, or remap).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, PushRosNamespace

from nao_retarget.lead import SIM_SERVO_LEAD     # s: retarget's lead for the simulated NAO

_TRUE = ("true", "1", "yes", "on")


def _dds_env(choice):
    """The environment the nodes get for dds_profile:=auto|none|PATH (see the module docstring)."""
    choice = choice.strip()
    if choice.lower() == "none":
        return {}
    if choice.lower() in ("", "auto"):
        if os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") or \
                os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") not in ("", "rmw_fastrtps_cpp"):
            return {}        # the user's own DDS set-up wins
        choice = os.path.join(get_package_share_directory("interaction_bringup"), "config",
                              "fastdds_discovery.xml")
    elif not os.path.isfile(choice):
        raise RuntimeError(f"pipeline.launch.py: dds_profile:={choice}: no such file")
    return {"FASTRTPS_DEFAULT_PROFILES_FILE": os.path.abspath(choice)}


def _nodes(context):
    cfg = {k: LaunchConfiguration(k).perform(context) for k in (
        "model", "algorithm", "namespace", "use_sim_time", "robot", "sim", "floating", "bag", "bag_loop",
        "markers", "params_file", "lookahead", "delay_monitor", "respawn", "respawn_delay",
        "dds_profile", "lead", "partner_to_robot", "partner_frame", "input_type", "contact_radius",
        "contact_source", "teach", "teach_topic", "library_dir", "body_selection",
        "reference_frame")}
    if not cfg["model"]:
        raise RuntimeError("pipeline.launch.py: the argument model:=/path/to/model.npz is required")
    robot = cfg["robot"].strip().lower()
    if robot not in ("sim", "naoqi"):
        raise RuntimeError(f"pipeline.launch.py: robot:={cfg['robot']} must be sim or naoqi")
    sim = cfg["sim"].strip().lower()
    sim = (robot == "sim") if sim in ("", "auto") else sim in _TRUE
    try:
        delay = float(cfg["respawn_delay"])
    except ValueError:
        raise RuntimeError(f"pipeline.launch.py: respawn_delay:={cfg['respawn_delay']} must be seconds") from None
    per_node = {"respawn": cfg["respawn"].lower() in _TRUE, "respawn_delay": delay,
                "additional_env": _dds_env(cfg["dds_profile"])}
    sim_time = cfg["use_sim_time"].lower() in _TRUE
    common = [cfg["params_file"], {"use_sim_time": sim_time}]
    la = cfg["lookahead"].strip().lower()
    try:
        lookahead = {"lookahead_mode": "auto"} if la == "auto" else {"lookahead": float(la or 0.0)}
    except ValueError:
        raise RuntimeError(f"pipeline.launch.py: lookahead:={cfg['lookahead']!r} must be seconds or auto") from None
    ld = cfg["lead"].strip().lower()
    try:
        lead = (SIM_SERVO_LEAD if robot == "sim" else 0.0) if ld in ("", "auto") else float(ld)
    except ValueError:
        raise RuntimeError(f"pipeline.launch.py: lead:={cfg['lead']!r} must be seconds or auto") from None
    # robot:=naoqi: retarget and the simulator speak naoqi_driver2 (topics joint_angles, joint_states).
    naoqi = {"interface": "naoqi", "command_topic": "joint_angles", "state_topic": "joint_states"} \
        if robot == "naoqi" else {}
    partner = {}        # where the partner is: one value for skeleton_ingest and retarget
    if cfg["partner_to_robot"].strip():
        try:
            partner["partner_to_robot"] = [float(v) for v in cfg["partner_to_robot"].replace(",", " ").split()]
        except ValueError:
            partner["partner_to_robot"] = []
        if len(partner["partner_to_robot"]) != 7:
            raise RuntimeError(f"pipeline.launch.py: partner_to_robot:={cfg['partner_to_robot']!r} "
                               f"must be 7 numbers 'x y z qx qy qz qw'")
    if cfg["partner_frame"].strip():
        partner["partner_frame"] = cfg["partner_frame"].strip()
    # input_type: the topic is that type's usual one (input_topic '' in the node), not the
    # parameter file's human/joint_states
    ingest = {"input_type": cfg["input_type"].strip(), "input_topic": ""} \
        if cfg["input_type"].strip() else {}
    for name in ("body_selection", "reference_frame"):      # the partner policy, ROS4HRI's frame
        if cfg[name].strip():
            ingest[name] = cfg[name].strip()
    contact = {}        # retarget's contact override (the nodes check the values)
    if cfg["contact_radius"].strip():
        try:
            contact["contact_radius"] = float(cfg["contact_radius"])
        except ValueError:
            raise RuntimeError(f"pipeline.launch.py: contact_radius:={cfg['contact_radius']!r} "
                               f"must be metres") from None
    if cfg["contact_source"].strip():
        contact["contact_source"] = cfg["contact_source"].strip()
    actions = [
        Node(package="interaction_learning", executable="skeleton_ingest", name="skeleton_ingest",
             parameters=[*common, {"model": cfg["model"]}, ingest, partner], output="screen",
             **per_node),
        Node(package="interaction_learning", executable="interaction_inference",
             name="interaction_inference", output="screen", **per_node,
             parameters=[*common, {"model": cfg["model"], "algorithm": cfg["algorithm"], **lookahead}]),
        Node(package="interaction_learning", executable="delay_monitor", name="delay_monitor",
             parameters=common, output="screen", condition=IfCondition(cfg["delay_monitor"]),
             additional_env=per_node["additional_env"]),
        Node(package="nao_retarget", executable="retarget", name="retarget", output="screen", **per_node,
             parameters=[*common, {"balance": cfg["floating"].lower() in _TRUE, "lead": lead},
                         {"interface": "naoqi"} if naoqi else {}, partner, contact]),
        Node(package="nao_sim_bridge", executable="nao_sim", name="nao_sim", output="screen", **per_node,
             parameters=[*common, {"floating": cfg["floating"].lower() in _TRUE}, naoqi],
             condition=IfCondition(str(sim).lower())),
        Node(package="interaction_learning", executable="interaction_markers",
             name="interaction_markers", parameters=common, output="screen", **per_node,
             condition=IfCondition(cfg["markers"])),
    ]
    if cfg["teach"].lower() in _TRUE:
        taught = {"library_dir": os.path.abspath(os.path.expanduser(cfg["library_dir"]))} \
            if cfg["library_dir"].strip() else {}
        actions.append(Node(package="interaction_learning", executable="teach", name="teach",
                            output="screen", **per_node,
                            parameters=[*common, {"input_topic": cfg["teach_topic"]}, taught,
                                        {k: v for k, v in partner.items() if k == "partner_to_robot"}]))
    if cfg["bag"]:
        args = [os.path.abspath(cfg["bag"]), "--topics", "/human/joint_states",
                "--wait-for-subscribers", "20"]
        if sim_time:
            args.append("--clock")
        if cfg["bag_loop"].lower() in _TRUE:
            args.append("--loop")
        actions.append(Node(package="interaction_learning", executable="bag_replay", name="bag_replay",
                            arguments=args, output="screen",
                            additional_env=per_node["additional_env"]))
    ns = cfg["namespace"].strip()
    return [GroupAction([PushRosNamespace(ns), *actions]) if ns else GroupAction(actions)]


def generate_launch_description():
    share = get_package_share_directory("interaction_bringup")
    args = [
        ("model", "", "model library file written by `train` (required)"),
        ("algorithm", "", "expected algorithm of the model file ('' = whatever it holds)"),
        ("namespace", "", "namespace of every node and topic, e.g. /robot1"),
        ("use_sim_time", "false", "follow /clock (with bag: bag_replay publishes it)"),
        ("robot", "sim", "robot interface: sim (JointState commands) or naoqi (naoqi_driver2)"),
        ("sim", "", "start the MuJoCo-simulated NAO (nao_sim); default: true for robot:=sim, "
                    "false for robot:=naoqi"),
        ("floating", "true", "simulated NAO on the floor (false: torso fixed)"),
        ("bag", "", "demonstration bag to replay into human/joint_states"),
        ("bag_loop", "false", "replay the bag in a loop"),
        ("markers", "true", "publish partner and response skeleton markers"),
        ("lookahead", "0", "interaction_inference's lookahead: seconds or auto"),
        ("delay_monitor", "true", "start delay_monitor (the delay budget; lookahead:=auto needs it)"),
        ("params_file", os.path.join(share, "config", "pipeline.yaml"), "the nodes' parameter file"),
        ("respawn", "true", "start a pipeline node again when it dies"),
        ("respawn_delay", "0.1", "seconds before a dead node is started again"),
        ("lead", "auto", "retarget's lead, s, against the servos' lag: auto = 0.15 for robot:=sim, "
                         "0 for robot:=naoqi"),
        ("dds_profile", "auto", "Fast DDS profile file for the nodes: auto (this package's "
                                "config/fastdds_discovery.xml unless the environment names one), "
                                "none, or a path"),
        ("partner_to_robot", "", "the partner skeleton's frame in NAO's torso frame, 'x y z qx qy "
                                 "qz qw', for skeleton_ingest and retarget ('' = the parameter file's)"),
        ("partner_frame", "", "the skeleton's tf frame: skeleton_ingest and retarget look it up on "
                              "/tf ('' = the static partner_to_robot)"),
        ("input_type", "", "skeleton_ingest's input: joint_state, azure_kinect, skeleton3d "
                           "(human/skeleton) or ros4hri (/humans/bodies/tracked + tf) ('' = the "
                           "parameter file's)"),
        ("body_selection", "", "whom skeleton_ingest answers: nearest, engaged (ros4hri) or fixed "
                               "('' = the parameter file's)"),
        ("reference_frame", "", "input_type ros4hri: the tf frame the bodies are read in "
                                "('' = torso)"),
        ("contact_radius", "", "retarget's contact override radius, m (0 = off; '' = the parameter file's)"),
        ("contact_source", "", "retarget's contact weight: geometric or model (interaction/contact) "
                               "('' = the parameter file's)"),
        ("teach", "false", "start the teach node (teach a behaviour live, doc/teach.md)"),
        ("teach_topic", "tracker/bodies", "teach's input: every tracked body's Skeleton3D"),
        ("library_dir", "", "teach's folder of taught behaviours ('' = the node's default)"),
    ]
    return LaunchDescription([DeclareLaunchArgument(n, default_value=d, description=h) for n, d, h in args]
                             + [OpaqueFunction(function=_nodes)])
