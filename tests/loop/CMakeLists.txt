tau_add_unit_test(loop_test SOURCES cyclic_test.cpp LIBS tau::loop)
tau_add_unit_test(controller_test SOURCES controller_test.cpp LIBS tau::loop)
tau_add_unit_test(histogram_test SOURCES histogram_test.cpp LIBS tau::loop)
tau_add_benchmark(controller_bench SOURCES controller_bench.cpp LIBS tau::loop)
