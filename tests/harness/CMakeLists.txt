tau_add_unit_test(alloc_counter_test SOURCES alloc_counter_test.cpp)

tau_add_vcan_test(socketcan_raw_test SOURCES socketcan_raw_test.cpp TIMEOUT 60)

add_test(NAME vcan_run_selftest
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vcan_run_selftest.sh ${TAU_VCAN_RUN})
set_tests_properties(vcan_run_selftest PROPERTIES LABELS vcan TIMEOUT 600 PROCESSORS 2)
