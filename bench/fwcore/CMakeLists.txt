selftouch_add_bench(SOURCES fwcore_bench.cpp LIBS selftouch::fw_sim)
