cmake_minimum_required(VERSION 3.16)
project(suspension_analysis_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# The pip-installed ros-jazzy-* wheels were built elsewhere: their exported
# *__rosidl_generator_py targets carry the build machine's Python include path, which does not
# exist here and breaks the generated C extension. Point every such imported target at this
# interpreter's include directory instead.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
macro(suspension_reset_python_includes)
  foreach(_pkg std_msgs builtin_interfaces service_msgs)
    if(TARGET ${_pkg}::${_pkg}__rosidl_generator_py)
      set_target_properties(${_pkg}::${_pkg}__rosidl_generator_py PROPERTIES
        INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS}")
    endif()
  endforeach()
endmacro()
suspension_reset_python_includes()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/CornerLoads.msg"
  "msg/ChassisState.msg"
  "msg/TyreSlip.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
