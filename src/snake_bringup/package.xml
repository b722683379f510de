<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_bringup</name>
  <version>0.1.0</version>
  <description>Start-up of the wheeled snake suite: bring-up of the nodes (one process each or composed), the launch plan, the goal command, the real-time mode, and the shipped config and launch files.</description>
  <maintainer email="maintainers@example.org">Snake suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>snake_model</exec_depend>
  <exec_depend>snake_sim</exec_depend>
  <exec_depend>snake_controller</exec_depend>
  <exec_depend>snake_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-faster-fifo</exec_depend>

  <exec_depend>snake_bag</exec_depend>
  <exec_depend>snake_node_kit</exec_depend>
  <exec_depend>snake_tools</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
