selftouch_add_test(test_control
  SOURCES servo_test.cpp controller_test.cpp
  LIBS selftouch::host_control
  LABELS unit)
# Separate binary: selftouch::test_no_malloc replaces the global operator new/delete to count every
# heap allocation (and adds its positive controls).
selftouch_add_test(test_control_no_malloc
  SOURCES no_malloc_test.cpp
  TEST_PREFIX control.
  LIBS selftouch::host_control selftouch::test_no_malloc
  LABELS unit)
# Eigen's malloc check is an eigen_assert: keep it armed in release builds too (NDEBUG would compile
# it out of the test's own Eigen code). The counting operator new covers the library code.
target_compile_options(test_control_no_malloc PRIVATE -UNDEBUG)
