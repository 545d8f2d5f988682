# Tests of the fake drive itself: the pure state machine (unit) and the runner + executable on vcan.
tau_add_unit_test(fake_test SOURCES drive_test.cpp control_test.cpp pump_test.cpp eds_test.cpp
                  LIBS tau::fake)
# The EDS generated from the drive's object dictionary (tools/tau-fake-drive), built first.
target_compile_definitions(fake_test PRIVATE
                           TAU_FAKE_EDS="$<TARGET_PROPERTY:tau_fake_drive_eds,EDS_FILE>")
add_dependencies(fake_test tau_fake_drive_eds)

tau_add_vcan_test(fake_vcan_test SOURCES fake_vcan_test.cpp
                  LIBS tau::fake tau::can TIMEOUT 120)
target_compile_definitions(fake_vcan_test PRIVATE TAU_FAKE_DRIVE_EXE="$<TARGET_FILE:tau-fake-drive>")
add_dependencies(fake_vcan_test tau-fake-drive)

tau_add_benchmark(fake_bench SOURCES fake_bench.cpp LIBS tau::fake)
