cmake_minimum_required(VERSION 3.8)
project(robust_traj_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/MotionRequest.msg"
  "msg/Plan.msg"
  "msg/Sway.msg"
  "msg/MoveSummary.msg"
  "srv/PlanMotion.srv"
  "srv/GetPlan.srv"
  DEPENDENCIES std_msgs builtin_interfaces trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
