# selftouch::fw_hal — the only contract between the portable firmware core and silicon.
# Header-only interfaces; implemented by firmware/board/stm32f405 (MCU) and firmware/sim (host).
add_library(selftouch_fw_hal INTERFACE)
add_library(selftouch::fw_hal ALIAS selftouch_fw_hal)
target_include_directories(selftouch_fw_hal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_fw_hal INTERFACE selftouch::common)
