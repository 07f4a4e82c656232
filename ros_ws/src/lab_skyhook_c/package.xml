<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lab_skyhook_c</name>
  <version>0.1.0</version>
  <description>An example of a lab's own controller node in C on rcl (issue 36): the paper's skyhook on the controller's topics, types and QoS; it replaces the toolkit's controller by nodes.controller.executable: lab_skyhook_c/skyhook_node.</description>
  <maintainer email="maintainers@airspring-hil.org">airspring-hil maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <depend>rcl</depend>
  <depend>rcutils</depend>
  <depend>rcl_yaml_param_parser</depend>
  <depend>rosidl_runtime_c</depend>
  <depend>airspring_msgs</depend>
  <depend>rosgraph_msgs</depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
