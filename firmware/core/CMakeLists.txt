# selftouch::fw_core — the portable firmware core (freestanding: no heap, no exceptions, no RTTI).
# Builds for the host (with firmware/sim) and for the STM32F405 (with firmware/board/stm32f405).
add_library(selftouch_fw_core STATIC
  src/baseline.cpp
  src/cop_correction.cpp
  src/device.cpp
  src/health.cpp
  src/pipeline.cpp
  src/scan_sequencer.cpp
  src/settings.cpp)
add_library(selftouch::fw_core ALIAS selftouch_fw_core)
target_include_directories(selftouch_fw_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_fw_core PUBLIC selftouch::fw_hal selftouch::common PRIVATE selftouch::freestanding)
selftouch_project_target(selftouch_fw_core)
# The core is built without RTTI (freestanding). On the host, UBSan's vptr check in RTTI-enabled
# consumers (tests, fw_sim, host/sim) needs the typeinfo of the core's one polymorphic class,
# fw::ScanSequencer (it implements hal interfaces): its translation unit keeps RTTI on host builds.
# The firmware image is built without RTTI everywhere.
if(NOT SELFTOUCH_FIRMWARE_BUILD)
  set_source_files_properties(src/scan_sequencer.cpp PROPERTIES COMPILE_OPTIONS -frtti)
endif()
