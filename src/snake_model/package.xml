<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_model</name>
  <version>0.1.0</version>
  <description>Kinematic and dynamic model of the wheeled snake robot (pure Python, no ROS).</description>
  <maintainer email="maintainers@example.org">Snake suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- numba (compiled O(n) kernels) has no rosdep key everywhere: pip install numba -->

  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
