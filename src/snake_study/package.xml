<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_study</name>
  <version>0.1.0</version>
  <description>Offline study of the wheeled snake suite, without ROS: the Section 4 experiment, the report from a bag, the figures, the manipulability maps and the parameter sweeps on Dask.</description>
  <maintainer email="maintainers@example.org">Snake suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>snake_model</exec_depend>
  <exec_depend>snake_sim</exec_depend>
  <exec_depend>snake_controller</exec_depend>
  <exec_depend>snake_msgs_py</exec_depend>
  <exec_depend>snake_node_kit</exec_depend>
  <exec_depend>snake_bag</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
