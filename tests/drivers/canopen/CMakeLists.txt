tau_add_unit_test(canopen_frames_test SOURCES frames_test.cpp LIBS tau::canopen)
tau_add_unit_test(canopen_master_test SOURCES master_test.cpp LIBS tau::canopen)
# The master's parts, each on its own (as lely-core tests csdo, ssdo and rpdo apart).
tau_add_unit_test(canopen_sdo_client_test SOURCES sdo_client_test.cpp LIBS tau::canopen)
tau_add_unit_test(canopen_configurator_test SOURCES configurator_test.cpp LIBS tau::canopen)
tau_add_unit_test(canopen_supervision_test SOURCES supervision_test.cpp LIBS tau::canopen)
tau_add_benchmark(canopen_cycle_bench SOURCES cycle_bench.cpp LIBS tau::canopen tau::test_support)
tau_add_unit_test(canopen_cia402_step_test SOURCES cia402_step_test.cpp LIBS tau::canopen)
tau_add_unit_test(canopen_eds_test SOURCES eds_test.cpp LIBS tau::canopen)
target_compile_definitions(canopen_eds_test PRIVATE
  TAU_EDS_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
# The in-memory CAN bus (mem:NAME): its rings, drops, wake-ups and no allocation per frame.
tau_add_unit_test(canopen_mem_bus_test SOURCES mem_bus_test.cpp LIBS tau::canopen THREADS)
