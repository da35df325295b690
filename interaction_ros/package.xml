<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>interaction_ros</name>
  <version>0.1.0</version>
  <description>The shared ROS layer of the interaction packages: the node base, declared and validated parameters, run_node, topic and QoS names, stamps, math-thread pinning.</description>
  <maintainer email="dev@interaction-learning.invalid">Interaction Learning developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <!-- node.run_moved (deprecated executable names) finds the new executable -->
  <exec_depend>ament_index_python</exec_depend>
  <!-- Python libraries (pip names in requirements.in) -->
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
