<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_controller_example</name>
  <version>0.1.0</version>
  <description>An example controller plugin of the wheeled snake suite: a serpenoid gait by joint PD control, steered toward the goal path.</description>
  <maintainer email="maintainers@example.org">Snake suite maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>snake_controller</exec_depend>
  <exec_depend>snake_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
