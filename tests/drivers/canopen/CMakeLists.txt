tau_add_unit_test(canopen_frames_test SOURCES frames_test.cpp LIBS tau::canopen_frames)
tau_add_unit_test(canopen_master_test SOURCES master_test.cpp LIBS tau::canopen)
