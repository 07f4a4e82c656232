cmake_minimum_required(VERSION 3.16)
project(lab_skyhook_c C CXX)

find_package(ament_cmake REQUIRED)
find_package(rcl REQUIRED)
find_package(rcutils REQUIRED)
find_package(rcl_yaml_param_parser REQUIRED)
find_package(rosidl_runtime_c REQUIRED)
find_package(airspring_msgs REQUIRED)
find_package(rosgraph_msgs REQUIRED)
# The PyPI wheels' rmw (Fast DDS) libraries need Python's symbols when they load (their
# rmw_dds_common message library links its Python generator): a C program of the wheels'
# ROS links libpython, which it never calls. A system ROS 2 does not need this.
find_package(Python3 3.11 REQUIRED COMPONENTS Interpreter Development.Embed)

add_executable(skyhook_node src/skyhook_node.c)
set_target_properties(skyhook_node PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_options(skyhook_node PRIVATE -Wall -Wextra)
# the messages' C type support only (their *_TARGETS lists also hold the Python generators,
# which a C program must not link)
target_link_libraries(skyhook_node
  rcl::rcl rcutils::rcutils rcl_yaml_param_parser::rcl_yaml_param_parser
  rosidl_runtime_c::rosidl_runtime_c
  airspring_msgs::airspring_msgs__rosidl_generator_c
  airspring_msgs::airspring_msgs__rosidl_typesupport_c
  rosgraph_msgs::rosgraph_msgs__rosidl_generator_c
  rosgraph_msgs::rosgraph_msgs__rosidl_typesupport_c
  Python3::Python
  m)
set_target_properties(skyhook_node PROPERTIES INSTALL_RPATH_USE_LINK_PATH TRUE)
# the wheels' rcl exports also name the Python generators of its interfaces; their Python
# symbols come from libpython (above) when the program loads, not at link time (and libpython
# is linked although the program calls none of it: no --as-needed, the toolchain's default)
target_link_options(skyhook_node PRIVATE "LINKER:--no-as-needed" "LINKER:--allow-shlib-undefined")

install(TARGETS skyhook_node DESTINATION lib/${PROJECT_NAME})
ament_package()
