# Benchmarks live next to the layer they measure (bench/<layer>_bench.cpp) and are collected into
# one binary, build/<preset>/bin/selftouch-bench, with selftouch_add_bench().
file(GLOB _selftouch_bench_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} *)
foreach(dir ${_selftouch_bench_dirs})
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${dir} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
