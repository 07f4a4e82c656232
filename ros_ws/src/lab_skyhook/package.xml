<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lab_skyhook</name>
  <version>0.1.0</version>
  <description>An example of a lab's own controller node (issue 36): plain rclpy on the controller's topics, types and QoS, no toolkit code; it replaces the toolkit's controller by the scenario field nodes.controller.executable: lab_skyhook/skyhook_node.</description>
  <maintainer email="maintainers@airspring-hil.org">airspring-hil maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>airspring_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
