selftouch_add_test(test_sim
  SOURCES closed_loop_test.cpp
  LIBS selftouch::host_sim
  LABELS sim)
target_compile_definitions(test_sim PRIVATE SELFTOUCH_SCENARIO_DIR="${CMAKE_SOURCE_DIR}/scenarios")
