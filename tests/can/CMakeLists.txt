# CAN: candump log format, reassembly into device time, SocketCAN transport (issue #8).
selftouch_add_test(test_can SOURCES can_log_test.cpp can_decoder_test.cpp can_transport_test.cpp LIBS selftouch::host_transport)
