# Drive-side tests, one subdirectory per owner/module.
foreach(dir socketcan canopen fake_drive integration)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
