# Thin command-line tools over the libraries; one subdirectory each.
foreach(tool tau-kin tau-calib tau-fake-drive tau-cell tau-latency)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${tool}/CMakeLists.txt)
    add_subdirectory(${tool})
  endif()
endforeach()
