<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nao_retarget</name>
  <version>0.1.0</version>
  <description>Correspondence from predicted human postures to NAO H25 joint commands: one NAO model source (URDF and MJCF), human forward kinematics, Pinocchio IK.</description>
  <maintainer email="dev@interaction-learning.invalid">Interaction Learning developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>interaction_ros</exec_depend>
  <exec_depend>interaction_learning</exec_depend>
  <!-- the deprecated `pipeline` executable finds interaction_bringup's at run time -->
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>interaction_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- interface:=naoqi also needs naoqi_bridge_msgs (NAO's driver messages), imported only
       there: not a dependency of the default (simulator) path. -->
  <!-- Python libraries (pip names in requirements.in: pin, daqp) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-daqp-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
