# End to end: tau-controller + fake drives on vcan + a DDS cell client, through tools/vcan-run.
add_executable(cell_e2e_test cell_e2e_test.cpp)
target_link_libraries(cell_e2e_test PRIVATE tau::cell_endpoint tau::fake tau::kin
                                            tau::comp tau::calib GTest::gtest_main)
target_compile_definitions(cell_e2e_test PRIVATE TAU_CONTROLLER_BIN="$<TARGET_FILE:tau-controller>"
                                                 TAU_CELL_BIN="$<TARGET_FILE:tau-cell>")
add_dependencies(cell_e2e_test tau-controller tau-cell)
tau_target_options(cell_e2e_test)
tau_use_test_pch(cell_e2e_test)
add_test(NAME cell_e2e_test
         COMMAND ${TAU_VCAN_RUN} -t 800 -- $<TARGET_FILE:cell_e2e_test>)
set_tests_properties(cell_e2e_test PROPERTIES
  LABELS e2e TIMEOUT 900 RUN_SERIAL TRUE
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/dds/cyclonedds-loopback.xml")

# tools/run-cell, shortened, from calibration to report; the report's numbers against thresholds.
add_test(NAME run_cell_report
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_cell_e2e.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/run-cell-report)
set_tests_properties(run_cell_report PROPERTIES
  LABELS e2e TIMEOUT 1200 RUN_SERIAL TRUE)

# tools/fault-campaign, short: every fault kind alone, then overlapping ones; its invariants.
add_test(NAME fault_campaign_short
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fault_campaign_e2e.sh ${PROJECT_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/fault-campaign-short)
set_tests_properties(fault_campaign_short PROPERTIES
  LABELS e2e TIMEOUT 1500 RUN_SERIAL TRUE)
