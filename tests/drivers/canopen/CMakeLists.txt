tau_add_unit_test(canopen_frames_test SOURCES frames_test.cpp LIBS tau::canopen_frames)
