tau_add_unit_test(service_config_test SOURCES config_test.cpp LIBS tau::service tomlplusplus::tomlplusplus)
target_compile_definitions(service_config_test PRIVATE
  TAU_EXAMPLE_CONFIG="${PROJECT_SOURCE_DIR}/systemd/controller.toml"
  TAU_FAKE_DRIVE_EDS="$<TARGET_PROPERTY:tau_fake_drive_eds,EDS_FILE>")
add_dependencies(service_config_test tau_fake_drive_eds)

add_test(NAME systemd_unit_verify
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_verify.sh
                 ${PROJECT_SOURCE_DIR}/systemd/tau-controller.service $<TARGET_FILE:tau-controller>)
set_tests_properties(systemd_unit_verify PROPERTIES LABELS unit TIMEOUT 60)

tau_add_unit_test(service_middleware_test SOURCES middleware_test.cpp LIBS tau::service)
# The loop thread with this thread as its middleware: every cross-thread access of the service.
tau_add_unit_test(service_loop_thread_test SOURCES loop_thread_test.cpp LIBS tau::service THREADS)
tau_add_unit_test(service_flight_recorder_test SOURCES flight_recorder_test.cpp LIBS tau::service)
tau_add_unit_test(service_summary_test SOURCES summary_test.cpp LIBS tau::service)
tau_add_unit_test(service_drive_limits_test SOURCES drive_limits_test.cpp LIBS tau::service)
# The loop's DriveBus over the CANopen master (the simulated bus of tests/support).
tau_add_unit_test(canopen_drive_bus_test SOURCES canopen_bus_test.cpp LIBS tau::service)

# The cell interface over real Cyclone DDS on loopback (the loop in-process, ideal drives).
# Also `threads` (a loop thread and a middleware thread): the tsan preset runs it.
add_executable(cell_interface_test cell_interface_test.cpp)
target_link_libraries(cell_interface_test PRIVATE tau::service tau::cell_endpoint tau::test_support GTest::gtest_main)
tau_target_options(cell_interface_test)
tau_use_test_pch(cell_interface_test)
gtest_discover_tests(cell_interface_test
  PROPERTIES LABELS dds RUN_SERIAL TRUE
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/dds/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)
tau_label_threads(cell_interface_test "dds;threads")

# The units' exposure (systemd-analyze security --offline=true) at most 1.5, and the needs the
# hardening keeps (limits, syscalls, CAN, no capabilities); the fake drives' template unit.
add_test(NAME systemd_unit_security
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_security.sh
                 ${PROJECT_SOURCE_DIR}/systemd/tau-controller.service 1.5
                 ${PROJECT_SOURCE_DIR}/systemd/controller.toml)
add_test(NAME systemd_fake_drive_unit_security
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_security.sh
                 ${PROJECT_SOURCE_DIR}/systemd/tau-fake-drive@.service 1.5)
add_test(NAME systemd_fake_drive_unit_verify
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_verify.sh
                 ${PROJECT_SOURCE_DIR}/systemd/tau-fake-drive@.service $<TARGET_FILE:tau-fake-drive>)
set_tests_properties(systemd_unit_security systemd_fake_drive_unit_security
                     systemd_fake_drive_unit_verify PROPERTIES LABELS unit TIMEOUT 60)

# The privilege model without systemd, in the vcan guest: the real controller as an unprivileged
# user with only the unit's limits gets SCHED_FIFO and locked memory (refused without them),
# and its system calls, socket families and IP destinations stay within the unit's lists.
# (The script runs itself through tools/vcan-run and checks the traces on the host.)
add_test(NAME service_unit_limits
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/unit_limits_vcan.sh
                 ${PROJECT_SOURCE_DIR}/systemd/tau-controller.service $<TARGET_FILE:tau-controller>
                 $<TARGET_FILE:tau-fake-drive> $<TARGET_FILE:tau-cell>)
set_tests_properties(service_unit_limits PROPERTIES
  LABELS e2e TIMEOUT 990 RUN_SERIAL TRUE
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/dds/cyclonedds-loopback.xml")

# The unit under a real systemd (issue 13): systemd as PID 1 in the vcan guest (tools/vcan-run
# --root DIR --init systemd) on a Debian 12 root made by mmdebstrap (cached per machine) with the
# .deb (tools/package --from this build, whose binaries are the package's code; or
# $TAU_SYSTEMD_DEB) installed: READY/STATUS,
# SCHED_FIFO and locked memory under the sandbox, watchdog and crash restarts (enable from the
# actual positions), systemctl stop during a move, a bad configuration and StartLimitBurst.
# TIMEOUT: the first run on a fresh machine makes the root (mmdebstrap: 31 s idle here), and in a
# tree the package cannot come from builds the package's own (12 min here), then the guest run
# (about 10 min with UML on this loaded 2-core host).
add_test(NAME service_unit_systemd
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/unit_systemd_vcan.sh)
set_tests_properties(service_unit_systemd PROPERTIES
  LABELS e2e TIMEOUT 3000 RUN_SERIAL TRUE PROCESSORS 2
  ENVIRONMENT "TAU_SYSTEMD_BUILD=${CMAKE_BINARY_DIR}")

# Security before the drives (issue 25), on a real vcan bus: DDS Security files the start
# refuses stop tau-controller before the master sends any CAN frame (candump sees none); good
# files reach the bus.
add_test(NAME service_security_before_can
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/security_before_can_vcan.sh $<TARGET_FILE:tau-controller>)
set_tests_properties(service_security_before_can PROPERTIES
  LABELS vcan TIMEOUT 700 RUN_SERIAL TRUE PROCESSORS 2
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/dds/cyclonedds-loopback.xml")

# tau-controller --set on the real binary (messages and exit statuses, --print-config) and the
# simulated cell's configuration (tools/cell/sim-controller.toml passes --check;
# tools/cell/common.sh cell_sim_config writes it with its options as --set).
add_test(NAME service_controller_set_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/controller_set_cli.sh $<TARGET_FILE:tau-controller>)
set_tests_properties(service_controller_set_cli PROPERTIES LABELS unit TIMEOUT 120)

# tau-controller natively on the in-memory CAN bus (mem:NAME, its fake drives in-process): no
# VM, no kernel CAN; enable, a move and disable over DDS on loopback with tau-cell.
add_test(NAME service_controller_mem_bus
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/controller_mem_bus.sh $<TARGET_FILE:tau-controller>
                 $<TARGET_FILE:tau-cell>)
set_tests_properties(service_controller_mem_bus PROPERTIES
  LABELS dds TIMEOUT 300 RUN_SERIAL TRUE
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/dds/cyclonedds-loopback.xml")
