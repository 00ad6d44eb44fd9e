cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

# The PyPI wheels export the include dir of the machine that built them;
# point it at this interpreter's (docs/ros2_from_pypi.md).
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
foreach(dep geometry_msgs std_msgs builtin_interfaces)
  if(TARGET ${dep}::${dep}__rosidl_generator_py)
    set_target_properties(${dep}::${dep}__rosidl_generator_py
      PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS}")
  endif()
endforeach()

# Only the message of upstream tf2_msgs that bags and Foxglove need; same
# definition, so the same RIHS01 type hash.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
