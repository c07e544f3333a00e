selftouch_add_test(test_host_base SOURCES config_test.cpp json_test.cpp atomic_file_test.cpp
  LIBS selftouch::host_base selftouch::app)
