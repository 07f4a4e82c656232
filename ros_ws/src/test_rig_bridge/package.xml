<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>test_rig_bridge</name>
  <version>0.1.0</version>
  <description>Bridge to the single-axis test rig of the HiL set-up; here a virtual rig: 10 ms position delay, air spring (linear or thermodynamic), 170 Hz force filter, safety state machine.</description>
  <maintainer email="maintainers@airspring-hil.org">airspring-hil maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>airspring_msgs</exec_depend>
  <exec_depend>hil_runtime</exec_depend>
  <exec_depend>quarter_car_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
