tau_add_unit_test(loop_test SOURCES cyclic_test.cpp LIBS tau::loop THREADS)
tau_add_unit_test(controller_test SOURCES controller_test.cpp LIBS tau::loop)
tau_add_unit_test(histogram_test SOURCES histogram_test.cpp LIBS tau::loop)
tau_add_benchmark(controller_bench SOURCES controller_bench.cpp LIBS tau::loop tau::service)
# The controller's parts, each on its own (controller_test keeps the orchestration).
tau_add_unit_test(loop_parts_test
  SOURCES move_queue_test.cpp command_checks_test.cpp stream_follower_test.cpp
          velocity_follower_test.cpp fault_reset_test.cpp
  LIBS tau::loop)
