# Board layer (firmware/board/stm32f405): the constexpr timing plan and register encoding on the
# host (unit), the tools/flash command lines (unit), and the real firmware image on QEMU (qemu).
selftouch_add_test(test_board_plan SOURCES timing_plan_test.cpp LIBS selftouch::common LABELS unit)
target_include_directories(test_board_plan PRIVATE ${CMAKE_SOURCE_DIR}/firmware/board/stm32f405/include)
