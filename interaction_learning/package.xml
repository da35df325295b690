<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>interaction_learning</name>
  <version>0.1.0</version>
  <description>Learning responsive robot behaviour by imitation: PPCA-IM and PM-IM interaction models, mocap import, MCAP bags, training and the online inference nodes.</description>
  <maintainer email="dev@interaction-learning.invalid">Interaction Learning developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>interaction_ros</exec_depend>
  <exec_depend>interaction_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <!-- /tf lookups (skeleton_ingest partner_frame), imported where installed -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- launch/deprecated/pipeline.launch.py, the old name of interaction_bringup's launch file
       (which depends on this package: it includes it by path, and is not listed here) -->
  <!-- input_type ros4hri (optional at run time: the node says so when it is missing) -->
  <exec_depend>hri_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- Python libraries (pip names in requirements.in) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-joblib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hmmlearn-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
