<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>airspring_compose</name>
  <version>0.1.0</version>
  <description>The composed graph: the five loop nodes and the recorder as separate rclpy nodes in one process, driven by one loop (as a ROS 2 component container holds several nodes), over the same topics and rmw as the graph of one process per node.</description>
  <maintainer email="maintainers@airspring-hil.org">airspring-hil maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>hil_runtime</exec_depend>
  <exec_depend>quarter_car_sim</exec_depend>
  <exec_depend>suspension_controller</exec_depend>
  <exec_depend>test_rig_bridge</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
