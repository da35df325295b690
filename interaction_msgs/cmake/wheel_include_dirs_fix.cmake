# Repair the include directories of ROS 2 message packages installed from PyPI wheels.
#
# Why: the `ros-jazzy-*-msgs` wheels were built on a manylinux image, and their exported CMake
# targets (share/<pkg>/cmake/export_<pkg>__rosidl_generator_pyExport.cmake) hard-code that image's
# Python and numpy include directories, e.g.
#   /opt/python/cp311-cp311/include/python3.11
#   /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include
# Those paths exist on no user machine, and CMake's generate step refuses imported targets whose
# INTERFACE_INCLUDE_DIRECTORIES name a missing path. rosidl_generate_interfaces() links our Python
# type support against these targets, so a build against the wheels fails without this repair.
#
# What: at the end of this directory's configure step (after every find_package, including those
# rosidl makes internally), each imported target's missing include directory is replaced by this
# machine's Python or numpy include directory, or dropped if it is neither. Installed files are
# never edited. On a standard ROS 2 install no path is missing, so this is a no-op.

function(_wheel_fix_imported_include_dirs)
  get_property(_targets DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  set(_python_found FALSE)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_fixed "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _fixed "${_dir}")
        continue()
      endif()
      set(_changed TRUE)
      if(NOT _python_found)
        find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
        set(_python_found TRUE)
      endif()
      if(_dir MATCHES "numpy/(_core|core)/include$")
        list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
      elseif(_dir MATCHES "include/python3")
        list(APPEND _fixed ${Python3_INCLUDE_DIRS})
      else()
        message(STATUS "wheel fix: dropping missing include dir of ${_target}: ${_dir}")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
      message(STATUS "wheel fix: ${_target} include dirs -> ${_fixed}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" CALL _wheel_fix_imported_include_dirs)
