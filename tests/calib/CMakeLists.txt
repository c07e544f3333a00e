selftouch_add_test(test_calib SOURCES csv_test.cpp rigid_fit_test.cpp cli_test.cpp
  LIBS selftouch::host_calib selftouch::calib_cli LABELS unit)
