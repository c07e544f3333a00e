selftouch_add_test(test_robot
  SOURCES spatial_test.cpp kinematics_test.cpp ik_test.cpp impedance_arm_test.cpp arm_model_test.cpp
  LIBS selftouch::host_robot
  LABELS unit)
# Separate binary: selftouch::test_no_malloc replaces the global operator new/delete to count every
# heap allocation (and adds its positive controls).
selftouch_add_test(test_robot_no_malloc
  SOURCES no_malloc_test.cpp
  TEST_PREFIX robot.
  LIBS selftouch::host_robot selftouch::test_no_malloc
  LABELS unit)
# Eigen's malloc check is an eigen_assert: keep it armed in release builds too (NDEBUG would compile
# it out of the test's own Eigen code). The counting operator new covers the library code.
target_compile_options(test_robot_no_malloc PRIVATE -UNDEBUG)
