# Minimal stand-in for ROS 2's tf2_msgs: only TFMessage, with the stock definition (so its type
# hash matches a stock install's). Built only where no tf2_msgs is installed: scripts/bootstrap
# puts a COLCON_IGNORE here when the ROS environment provides tf2_msgs (see README.md).
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
