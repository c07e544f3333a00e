selftouch_add_bench(SOURCES wire_bench.cpp LIBS selftouch::common)
