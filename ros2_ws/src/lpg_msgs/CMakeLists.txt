cmake_minimum_required(VERSION 3.16)
project(lpg_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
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

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ContactPatch.msg"
  "msg/ContactPhase.msg"
  "msg/Footstep.msg"
  "msg/ContactPlan.msg"
  "msg/ContactSequence.msg"
  "msg/ContactPointForce.msg"
  "msg/ContactForce.msg"
  "msg/CentroidalState.msg"
  "msg/CentroidalTrajectory.msg"
  "msg/SolverStatus.msg"
  "msg/ContactSurface.msg"
  "msg/Terrain.msg"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces
)

# Sourcing the workspace must make the ament index complete: the prefixes
# our message dependencies were found in (with the PyPI wheels the venv,
# which has no setup script of its own) go onto AMENT_PREFIX_PATH behind the
# workspace, or ros2cli stops at "Unknown package 'std_msgs'". One hook in
# two forms: the .dsv for colcon's setup.sh, the .sh for ament's
# local_setup.sh. Both run a package's hooks sorted by name: this one
# prepends before ament_prefix_path prepends the package itself.
set(_underlay_prefixes "")
foreach(dep std_msgs geometry_msgs builtin_interfaces)
  get_filename_component(_prefix "${${dep}_DIR}/../../.." ABSOLUTE)  # <prefix>/share/<dep>/cmake
  list(APPEND _underlay_prefixes "${_prefix}")
endforeach()
list(REMOVE_DUPLICATES _underlay_prefixes)
set(AMENT_CMAKE_ENVIRONMENT_HOOKS_DESC_ament_index_underlay
  "prepend-non-duplicate;AMENT_PREFIX_PATH;${_underlay_prefixes}")
set(_quoted "")
foreach(_prefix ${_underlay_prefixes})
  list(APPEND _quoted "\"${_prefix}\"")
endforeach()
list(JOIN _quoted " " LPG_MSGS_UNDERLAY_PREFIXES_SH)
ament_environment_hooks("${CMAKE_CURRENT_SOURCE_DIR}/env-hooks/ament_index_underlay.sh.in")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
