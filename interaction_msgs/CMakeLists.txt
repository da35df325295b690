cmake_minimum_required(VERSION 3.16)
project(interaction_msgs)

if(CMAKE_COMPILER_IS_GNUCXX OR CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_compile_options(-Wall -Wextra -Wpedantic)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AgentPosture.msg"
  "msg/InteractionResponse.msg"
  "msg/BehaviorLikelihoods.msg"
  "msg/Skeleton3D.msg"
  "msg/PartnerForecast.msg"
  "msg/ContactPhase.msg"
  "msg/FollowedPartner.msg"
  "srv/LoadModel.srv"
  "srv/ForgetBehavior.srv"
  "srv/StartTeaching.srv"
  "action/TeachBehavior.action"
  DEPENDENCIES std_msgs builtin_interfaces geometry_msgs action_msgs
)

# No-op on a standard ROS install; repairs imported targets of ROS wheels (see the file).
include(cmake/wheel_include_dirs_fix.cmake)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
