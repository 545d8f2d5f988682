# Tests of the tools: tau-cell's parts without DDS traffic (tools/tau-cell, library
# tau_cell_core), and tau-kin's and tau-calib's command lines. Their shared command-line parser
# (controller/cli) is tested in tests/cli.
if(TARGET tau_cell_core)
  tau_add_unit_test(tau_cell_test SOURCES tau_cell_test.cpp LIBS tau_cell_core)
  tau_add_unit_test(tau_cell_progress_test SOURCES progress_test.cpp LIBS tau_cell_core)
  tau_add_unit_test(tau_cell_zero_test SOURCES zero_test.cpp LIBS tau_cell_core tau::service)
  target_compile_definitions(tau_cell_zero_test PRIVATE
                             TAU_EXAMPLE_CONFIG="${PROJECT_SOURCE_DIR}/systemd/controller.toml")
endif()

# tools/cell/campaign_check.py (the fault campaign's invariants) on synthetic runs.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME campaign_check_test
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/campaign_check_test.py)
set_tests_properties(campaign_check_test PROPERTIES LABELS unit TIMEOUT 120)

if(TARGET tau-kin)
  tau_add_unit_test(tau_kin_cli_test SOURCES tau_kin_cli_test.cpp
                    LIBS tau::kin tau::comp)
  target_compile_definitions(tau_kin_cli_test PRIVATE TAU_KIN_EXE="$<TARGET_FILE:tau-kin>"
                             TAU_REF_TOML_PATH="${TAU_DATA_DIR_BUILD}/tau-ref-1.toml")
  add_dependencies(tau_kin_cli_test tau-kin)
endif()

add_test(NAME tau_calib_cli_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tau_calib_cli_test.sh $<TARGET_FILE:tau-calib>)
set_tests_properties(tau_calib_cli_test PROPERTIES LABELS unit TIMEOUT 300)

# tools/rt-check --native (issue 27) still runs and prints its format: --no-rt (SCHED_OTHER, the
# simulated cell's supervision), 2 s per run, the built tau-controller and tau-cell on the
# in-memory CAN bus, DDS on loopback; no timing goal is checked. Serial: it runs cyclictest
# and the controller at once and takes both CPUs for a few seconds.
if(TARGET tau-controller AND TARGET tau-cell)
  add_test(NAME rt_check_native
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rt_check_native.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(rt_check_native PROPERTIES LABELS dds TIMEOUT 300 RUN_SERIAL TRUE)
endif()

# tau-latency (tools/tau-latency): its arithmetic, and smoke runs natively on the in-memory bus
# (50 commands) and in a vcan guest (20), DDS on loopback (output and that every command moved;
# no timing).
if(TARGET tau-latency)
  tau_add_unit_test(tau_latency_test SOURCES tau_latency_test.cpp LIBS tau_latency_core)
  add_test(NAME tau_latency_smoke
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tau_latency_smoke.sh $<TARGET_FILE:tau-latency>)
  set_tests_properties(tau_latency_smoke PROPERTIES
    LABELS dds TIMEOUT 300 RUN_SERIAL TRUE
    ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/dds/cyclonedds-loopback.xml")
  # The same on vcan in a guest (tools/tau-latency/run-vcan): 20 commands, about 11 s in UML.
  add_test(NAME tau_latency_vcan_smoke
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tau_latency_smoke.sh --vcan ${CMAKE_BINARY_DIR})
  set_tests_properties(tau_latency_vcan_smoke PROPERTIES
    LABELS vcan TIMEOUT 600 PROCESSORS 2)
endif()
