cmake_minimum_required(VERSION 3.16)
project(airspring_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/RoadPreview.msg"
  "msg/QuarterCarState.msg"
  "msg/ActuatorCommand.msg"
  "msg/ActuatorState.msg"
  "msg/RigCommand.msg"
  "msg/RigFeedback.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
