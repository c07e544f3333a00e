# selftouch::common — freestanding C++20 shared bit-exactly by firmware and host:
# fixed point, taxel geometry, the feature kernel, the wire codecs. No heap, no exceptions, no RTTI.

# Sources are grouped by area so that parallel work on different areas merges cleanly.
set(SELFTOUCH_COMMON_FIXED_SOURCES)
set(SELFTOUCH_COMMON_FEATURE_SOURCES src/features/kernel.cpp)
set(SELFTOUCH_COMMON_WIRE_SOURCES
  src/wire/crc.cpp
  src/wire/usb_messages.cpp
  src/wire/stream_decoder.cpp
  src/wire/can_messages.cpp)

add_library(selftouch_common STATIC
  src/status.cpp
  ${SELFTOUCH_COMMON_FIXED_SOURCES}
  ${SELFTOUCH_COMMON_FEATURE_SOURCES}
  ${SELFTOUCH_COMMON_WIRE_SOURCES})
add_library(selftouch::common ALIAS selftouch_common)
target_include_directories(selftouch_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_common PRIVATE selftouch::freestanding)
selftouch_project_target(selftouch_common)
