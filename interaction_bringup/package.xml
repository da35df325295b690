<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>interaction_bringup</name>
  <version>0.1.0</version>
  <description>Bringing the interaction graph up: the launch file and its parameters, the Fast DDS discovery profile, the nodes composed in one process, the launcher of node processes.</description>
  <maintainer email="dev@interaction-learning.invalid">Interaction Learning developers</maintainer>
  <license>Apache-2.0</license>

  <!-- the packages whose executables the launch file, the composed executables and the
       process launcher start -->
  <exec_depend>interaction_ros</exec_depend>
  <exec_depend>interaction_learning</exec_depend>
  <exec_depend>nao_retarget</exec_depend>
  <exec_depend>nao_sim_bridge</exec_depend>
  <exec_depend>interaction_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
