# Drive-side libraries: SocketCAN transport, CANopen/CiA 402 master, the fake drive.
foreach(module can canopen fake)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
