# SocketCAN link of the sim HAL (hal::CanLink over a raw CAN socket) and selftouch-fw-sim-can, a
# simulated board streaming on a CAN interface in real time (docs/can.md). Host builds only.
add_library(selftouch_fw_sim_socketcan STATIC src/socketcan_link.cpp)
add_library(selftouch::fw_sim_socketcan ALIAS selftouch_fw_sim_socketcan)
target_include_directories(selftouch_fw_sim_socketcan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_fw_sim_socketcan PUBLIC selftouch::fw_hal)
selftouch_project_target(selftouch_fw_sim_socketcan)

add_executable(selftouch-fw-sim-can src/fw_sim_can_main.cpp)
target_link_libraries(selftouch-fw-sim-can PRIVATE selftouch::fw_sim_socketcan selftouch::fw_sim
                                                   selftouch::host_base selftouch::warnings selftouch::sanitizers)
