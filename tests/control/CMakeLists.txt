selftouch_add_test(test_control
  SOURCES servo_test.cpp controller_test.cpp
  LIBS selftouch::host_control
  LABELS unit)
# Separate binary: it replaces the global operator new/delete to count every heap allocation.
selftouch_add_test(test_control_no_malloc
  SOURCES no_malloc_test.cpp
  LIBS selftouch::host_control
  LABELS unit)
