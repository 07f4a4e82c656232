<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>airspring_graph</name>
  <version>0.1.0</version>
  <description>The model of the whole HiL graph, without ROS: the graph specification (nodes, parameter tables, wiring, metric schema), the offline reference simulation, the exact linear analysis and the paper's numbers.</description>
  <maintainer email="maintainers@airspring-hil.org">airspring-hil maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hil_runtime</exec_depend>
  <exec_depend>quarter_car_sim</exec_depend>
  <exec_depend>suspension_controller</exec_depend>
  <exec_depend>test_rig_bridge</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
