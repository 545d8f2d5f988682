tau_add_unit_test(motion_test
                  SOURCES linear_move_test.cpp velocity_ramp_test.cpp time_scale_test.cpp
                          stream_interpolator_test.cpp
                  LIBS tau::motion)
