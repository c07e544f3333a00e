selftouch_add_test(test_features SOURCES kernel_test.cpp geometry_test.cpp LIBS selftouch::common LABELS unit)
