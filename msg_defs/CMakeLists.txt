cmake_minimum_required(VERSION 3.16)
project(salt_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GoalRequest.msg"
  "msg/GoalSuggestion.msg"
  "msg/StateStamped.msg"
  "msg/ActionStamped.msg"
  "msg/MonitorStatus.msg"
  "msg/ExecutionOutcome.msg"
  "msg/GoalRelease.msg"
  "srv/RespondToSuggestion.srv"
  "srv/EvaluateGoals.srv"
  "srv/EvaluateStates.srv"
  "srv/ResetState.srv"
  "action/ExecuteGoal.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)

# The PyPI ROS 2 wheels export CMake targets whose include directories name the machine that
# built them (/opt/python/...), which makes the generate step fail. Drop the entries that do not
# exist here. On a normal ROS 2 install every entry exists and nothing changes.
function(salt_drop_missing_includes)
  get_directory_property(_targets IMPORTED_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      set(_kept "")
      foreach(_d IN LISTS _dirs)
        if(EXISTS "${_d}" OR _d MATCHES "^\\$<")
          list(APPEND _kept "${_d}")
        endif()
      endforeach()
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()
salt_drop_missing_includes()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
