# The CANopen master with the fake drives on vcan (one binary: each run boots UML once).
tau_add_vcan_test(canopen_master_vcan_test SOURCES master_fake_test.cpp
                  LIBS tau::canopen tau::fake tau::service TIMEOUT 300)
target_compile_definitions(canopen_master_vcan_test PRIVATE
  TAU_FAKE_DRIVE_EDS="$<TARGET_PROPERTY:tau_fake_drive_eds,EDS_FILE>")
add_dependencies(canopen_master_vcan_test tau_fake_drive_eds)

# Safe torque off end to end: the loop over the master against the fake drives' STO, switched
# through the fake's control socket (its own binary: one UML boot).
tau_add_vcan_test(sto_vcan_test SOURCES sto_vcan_test.cpp
                  LIBS tau::canopen tau::fake tau::service tau::loop TIMEOUT 300)

# Over vcan: SYNC -> last TPDO1 (re-runs itself through tools/vcan-run when there is no vcan0).
tau_add_benchmark(canopen_sync_latency_bench SOURCES sync_latency_bench.cpp
                  LIBS tau::canopen tau::fake)
if(TARGET canopen_sync_latency_bench)
  target_compile_definitions(canopen_sync_latency_bench PRIVATE TAU_VCAN_RUN="${TAU_VCAN_RUN}")
endif()

# The master against the same fake drives on the in-memory bus (mem:NAME), natively: no VM.
tau_add_unit_test(canopen_master_mem_test SOURCES master_mem_test.cpp
                  LIBS tau::canopen tau::fake THREADS)
