tau_add_unit_test(calib_generic_test SOURCES generic_test.cpp LIBS tau::calibration)
tau_add_unit_test(calib_test SOURCES calibration_test.cpp LIBS tau::calibration tau::kinematics)
