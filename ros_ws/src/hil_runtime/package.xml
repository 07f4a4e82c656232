<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hil_runtime</name>
  <version>0.1.0</version>
  <description>The shared runtime of the HiL graph's nodes: wiring, vocabulary, topic contract, the loop node base with its pacing, wait-set loop and diagnostics, parameter machinery, and the clock/recorder node sim_clock with its bag writer.</description>
  <maintainer email="maintainers@airspring-hil.org">airspring-hil maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>airspring_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
