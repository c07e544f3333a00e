selftouch_add_test(test_wire
  SOURCES golden_test.cpp crc_test.cpp decoder_test.cpp roundtrip_test.cpp can_test.cpp
  LIBS selftouch::common
  LABELS unit)
