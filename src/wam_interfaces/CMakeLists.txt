cmake_minimum_required(VERSION 3.16)
project(wam_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(action_msgs REQUIRED)

# One interface file per line; keep the list sorted within each group.
set(interface_files
  "msg/ContactModel.msg"
  "msg/EncoderCounts.msg"
  "msg/HybridReference.msg"
  "msg/JointAccelerations.msg"
  "msg/JointTorqueCommand.msg"
  "msg/MotorCurrentCommand.msg"
  "srv/CalibrateForceSensor.srv"
  "srv/InterpolateOrientation.srv"
  "srv/PlanConstrainedTrajectory.srv"
  "srv/ResetSimulation.srv"
  "srv/SetDisturbances.srv"
  "srv/SetEnvironment.srv"
  "action/ExecuteHybridTrajectory.action"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${interface_files}
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs trajectory_msgs sensor_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
