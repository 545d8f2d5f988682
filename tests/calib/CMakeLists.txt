tau_add_unit_test(calib_generic_test SOURCES generic_test.cpp LIBS tau::calib)
tau_add_unit_test(calib_test SOURCES calibration_test.cpp verify_test.cpp pose_selection_test.cpp
                  frame_test.cpp
                  LIBS tau::calib tau::comp tau::kin)

add_test(NAME tau_calib_cli_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tau_calib_cli_test.sh $<TARGET_FILE:tau-calib>)
set_tests_properties(tau_calib_cli_test PROPERTIES LABELS unit TIMEOUT 300)

