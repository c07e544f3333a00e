# selftouch::fw_usb — the portable USB full-speed device stack (descriptors, chapter-9 requests,
# DFU runtime, bulk stream packetisation). Freestanding; reaches hardware only through UsbDriver.
add_library(selftouch_fw_usb STATIC src/device.cpp)
add_library(selftouch::fw_usb ALIAS selftouch_fw_usb)
target_include_directories(selftouch_fw_usb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_fw_usb PUBLIC selftouch::common PRIVATE selftouch::freestanding)
selftouch_project_target(selftouch_fw_usb)
if(TARGET selftouch_fw_hal)
  target_link_libraries(selftouch_fw_usb PUBLIC selftouch::fw_hal)  # hal_link.hpp
endif()
