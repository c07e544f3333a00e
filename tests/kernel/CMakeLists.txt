# Kernel-in-the-loop harness (label `kernel`) and its smoke test. Other areas include
# KernelTest.cmake themselves (tests/ folders are added in alphabetical order).
include(${CMAKE_CURRENT_SOURCE_DIR}/KernelTest.cmake)

# Boots, loads vcan + can-raw, creates vcan0 (CAN FD MTU), round-trips classic, extended and FD frames
# through candump/cansend.
selftouch_add_kernel_test(kernel_smoke
  GUEST_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/guest/smoke.sh
  TOOLS candump cansend ip
  MODULES vcan can-raw
  TIMEOUT 60)

# The harness itself: a guest script's exit status must come back through isa-debug-exit intact
# (status 3 -> QEMU exit 7 -> reported as 3), so a failing guest can never pass by accident.
selftouch_add_kernel_test(kernel_harness_status
  GUEST_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/guest/status.sh
  EXPECT_STATUS 3
  TIMEOUT 60)
