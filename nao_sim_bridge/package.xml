<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nao_sim_bridge</name>
  <version>0.1.0</version>
  <description>MuJoCo-simulated NAO H25 driven by ROS 2 joint commands, publishing joint states.</description>
  <maintainer email="dev@interaction-learning.invalid">Interaction Learning developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <!-- /tf and /tf_static (optional at run time: without it nao_sim says so once and goes on) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>nao_retarget</exec_depend>
  <exec_depend>interaction_ros</exec_depend>
  <!-- Python libraries (pip names in requirements.in: mujoco; pillow for the snapshot service) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
