selftouch_add_test(test_fwcore
  SOURCES scan_sequencer_test.cpp pipeline_test.cpp settings_test.cpp health_test.cpp
  LIBS selftouch::fw_core
  LABELS unit)
selftouch_add_test(test_fwsim
  SOURCES frame_simulator_test.cpp sim_board_test.cpp replay_test.cpp
  LIBS selftouch::fw_sim
  LABELS unit)
