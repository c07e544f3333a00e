selftouch_add_test(test_wire
  SOURCES golden_test.cpp crc_test.cpp decoder_test.cpp roundtrip_test.cpp can_test.cpp byte_order_test.cpp
  LIBS selftouch::common
  LABELS unit)
# The golden test checks that every golden byte string is printed in docs/protocol.md.
target_compile_definitions(test_wire PRIVATE SELFTOUCH_PROTOCOL_MD="${CMAKE_SOURCE_DIR}/docs/protocol.md")
