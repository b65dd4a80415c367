cmake_minimum_required(VERSION 3.8)
project(argus_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Sighting.msg"
  "msg/MapTiles.msg"
  "msg/Sensing.msg"
  "msg/UavAction.msg"
  "msg/TargetStates.msg"
  "msg/MissionMetrics.msg"
  "msg/Inbox.msg"
  "msg/MissionSpec.msg"
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
