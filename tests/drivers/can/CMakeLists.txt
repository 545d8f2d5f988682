tau_add_unit_test(can_error_frame_test SOURCES error_frame_test.cpp LIBS tau::can)
tau_add_unit_test(can_link_info_test SOURCES link_info_test.cpp LIBS tau::can)
tau_add_vcan_test(can_endpoint_test SOURCES endpoint_test.cpp LIBS tau::can TIMEOUT 90)
