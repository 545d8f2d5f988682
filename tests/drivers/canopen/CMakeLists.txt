tau_add_unit_test(canopen_frames_test SOURCES frames_test.cpp LIBS tau::canopen)
tau_add_unit_test(canopen_master_test SOURCES master_test.cpp LIBS tau::canopen)
tau_add_benchmark(canopen_cycle_bench SOURCES cycle_bench.cpp LIBS tau::canopen)
