# Tests of the fake drive itself: the pure state machine (unit) and the runner + executable on vcan.
tau_add_unit_test(fake_drive_test SOURCES drive_test.cpp control_test.cpp pump_test.cpp LIBS tau::fake_drive)

tau_add_vcan_test(fake_drive_vcan_test SOURCES fake_drive_vcan_test.cpp
                  LIBS tau::fake_drive tau::socketcan TIMEOUT 120)
target_compile_definitions(fake_drive_vcan_test PRIVATE TAU_FAKE_DRIVE_EXE="$<TARGET_FILE:tau-fake-drive>")
add_dependencies(fake_drive_vcan_test tau-fake-drive)

tau_add_benchmark(fake_drive_bench SOURCES fake_drive_bench.cpp LIBS tau::fake_drive)
