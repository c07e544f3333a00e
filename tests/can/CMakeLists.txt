# CAN: candump log format, reassembly into device time, SocketCAN transport (issue #8).
selftouch_add_test(test_can SOURCES can_log_test.cpp can_decoder_test.cpp can_transport_test.cpp LIBS selftouch::host_transport)

# Kernel-in-the-loop (label kernel): the simulated board streams on vcan0 at 1.9 kHz for 21 s into
# `selftouch can stream`; candump capture + replay; injected garbage; command round trips.
include(${PROJECT_SOURCE_DIR}/tests/kernel/KernelTest.cmake)
selftouch_add_kernel_test(can_stream_vcan
  GUEST_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/guest/can_stream.sh
  BINARIES selftouch selftouch-fw-sim-can
  TOOLS candump cansend ip
  MODULES vcan can-raw
  ENV CAN_STREAM_SECONDS=21
  MEMORY 512
  TIMEOUT 150
  LABELS can)
