# The controller's modules, one subdirectory each. Dependencies point one way:
#   kin <- calib/comp <- motion/loop <- service; dds (the middleware bridge) <- service;
#   cli (the command-line parser of tau-controller and of the tools) <- service, tools
foreach(module cli kin calib comp motion loop dds service)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
