<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_node_kit</name>
  <version>0.1.0</version>
  <description>Process kit of the wheeled snake suite's ROS nodes and commands: parameters declared from the schema, the node runner, command-line argument types, package share lookup, throttled logs and the CPU meter, and the Fast DDS profile.</description>
  <maintainer email="maintainers@example.org">Snake suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>snake_model</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
