# Included after project() (CMAKE_PROJECT_INCLUDE) when building interfaces/ against the
# ROS 2 wheels from PyPI: their exported *__rosidl_generator_py targets name the Python and
# numpy include directories of the machine that built the wheels, which do not exist here
# and make CMake refuse to generate.  At the end of configuration, drop every include
# directory of an imported target that does not exist; the package's own targets get this
# interpreter's includes from python_cmake_module as usual.
function(_asoc_drop_missing_imported_includes)
  get_directory_property(targets DIRECTORY "${CMAKE_SOURCE_DIR}" IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(kept "")
    foreach(dir IN LISTS dirs)
      if(dir MATCHES "^\\$<" OR EXISTS "${dir}")
        list(APPEND kept "${dir}")
      endif()
    endforeach()
    set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${kept}")
  endforeach()
endfunction()
cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _asoc_drop_missing_imported_includes)
