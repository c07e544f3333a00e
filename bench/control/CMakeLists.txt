selftouch_add_bench(SOURCES control_bench.cpp LIBS selftouch::host_control)
