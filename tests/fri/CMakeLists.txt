selftouch_add_test(test_fri_codec
  SOURCES codec_test.cpp guard_test.cpp
  LIBS selftouch::host_fri
  LABELS unit fri)
# Real UDP sockets on 127.0.0.1 (ephemeral ports): the FriClient against the SimulatedKrc.
selftouch_add_test(test_fri_loopback
  SOURCES loopback_test.cpp
  LIBS selftouch::host_fri
  LABELS fri
  TIMEOUT 120)
