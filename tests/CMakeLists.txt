# Test suites, one folder per layer/tier. Labels: unit, fil, fri, qemu, kernel, sim.
file(GLOB _selftouch_test_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} *)
list(SORT _selftouch_test_dirs)
foreach(dir ${_selftouch_test_dirs})
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${dir} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
