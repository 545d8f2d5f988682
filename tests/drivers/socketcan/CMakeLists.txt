tau_add_unit_test(socketcan_error_frame_test SOURCES error_frame_test.cpp LIBS tau::socketcan)
tau_add_vcan_test(socketcan_endpoint_test SOURCES endpoint_test.cpp LIBS tau::socketcan TIMEOUT 90)
