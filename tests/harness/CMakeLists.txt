tau_add_unit_test(alloc_counter_test SOURCES alloc_counter_test.cpp)

# Timeouts here only stop a hung run. Measured on the 2-core AMD EPYC kind: socketcan_raw_test
# 7 s idle (UML), 135 s in QEMU/TCG beside a -j2 ASan build (load average 11-13);
# vcan_run_selftest (every backend the machine offers, four guest runs each, three UML probe
# boots, a hanging-KVM probe at its 5 s limit): 75 s idle for UML and QEMU/TCG (128 s before
# the guests' boot was cut from 5.1 to 1.5 s and the probe's limit from 20 to 5 s); 169 s
# beside other builds (load average 2.5-5), 937 s in a CI rehearsal, with the slower boot.
tau_add_vcan_test(socketcan_raw_test SOURCES socketcan_raw_test.cpp TIMEOUT 120)

add_test(NAME vcan_run_selftest
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vcan_run_selftest.sh ${TAU_VCAN_RUN})
set_tests_properties(vcan_run_selftest PROPERTIES LABELS vcan TIMEOUT 1500 PROCESSORS 2)
