selftouch_add_bench(SOURCES feature_kernel_bench.cpp LIBS selftouch::common)
