# The controller's modules, one subdirectory each. Dependencies point one way:
#   kinematics <- calibration/compensation <- motion/loop <- service
foreach(module kinematics calibration compensation motion loop bridge service)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
