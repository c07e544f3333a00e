selftouch_add_bench(SOURCES robot_bench.cpp LIBS selftouch::host_robot)
