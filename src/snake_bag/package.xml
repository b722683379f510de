<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_bag</name>
  <version>0.1.0</version>
  <description>Bag library of the wheeled snake suite: rosbag2-format MCAP writer, reader, scan, recovery and summary, and the message definitions it embeds. No ROS imports.</description>
  <maintainer email="maintainers@example.org">Snake suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
