# Drive-side tests, one subdirectory per owner/module.
foreach(dir can canopen fake integration)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
