selftouch_add_test(test_fri_codec
  SOURCES codec_test.cpp guard_test.cpp
  LIBS selftouch::host_fri
  LABELS unit fri)
# Real UDP sockets on 127.0.0.1 (ephemeral ports): the FriClient against the SimulatedKrc at up to
# 1 kHz with latency and quality bounds. RUN_SERIAL: on a 2-core machine a CPU-heavy test beside it
# (the ASan build's closed-loop scenarios) delays answers enough for the KRC to fall back.
selftouch_add_test(test_fri_loopback
  SOURCES loopback_test.cpp
  LIBS selftouch::host_fri
  LABELS fri
  TIMEOUT 120
  RUN_SERIAL)
