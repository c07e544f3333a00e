selftouch_add_test(test_robot
  SOURCES spatial_test.cpp kinematics_test.cpp ik_test.cpp impedance_arm_test.cpp arm_model_test.cpp
  LIBS selftouch::host_robot
  LABELS unit)
# Separate binary: it replaces the global operator new/delete to count every heap allocation.
selftouch_add_test(test_robot_no_malloc
  SOURCES no_malloc_test.cpp
  LIBS selftouch::host_robot
  LABELS unit)
