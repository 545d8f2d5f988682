# Tests of the fake drive itself: the pure state machine (unit) and the runner + executable on vcan.
tau_add_unit_test(fake_drive_test SOURCES drive_test.cpp LIBS tau::fake_drive)
