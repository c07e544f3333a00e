# selftouch::host_fri — FRI 1.x (KUKA LWR 4) codec, the remote endpoint (FriClient) with its
# command guard, and the simulated KRC (SimulatedKrc / FriSimulator). docs/fri.md.
add_library(selftouch_host_fri STATIC
  src/protocol.cpp
  src/handshake.cpp
  src/guard.cpp
  src/udp.cpp
  src/client.cpp
  src/simulator.cpp)
add_library(selftouch::host_fri ALIAS selftouch_host_fri)
target_include_directories(selftouch_host_fri PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(selftouch_host_fri PUBLIC selftouch::host_robot Threads::Threads)
selftouch_project_target(selftouch_host_fri)

selftouch_add_cli_command(SOURCES src/fri_sim_command.cpp LIBS selftouch::host_fri)
