selftouch_add_test(test_fixed SOURCES fixed_test.cpp fixed_text_test.cpp LIBS selftouch::common LABELS unit)
