tau_add_unit_test(calib_generic_test SOURCES generic_test.cpp LIBS tau::calib)
tau_add_unit_test(calib_test SOURCES calibration_test.cpp verify_test.cpp pose_selection_test.cpp
                  frame_test.cpp
                  LIBS tau::calib tau::comp tau::kin)

# The 10-seed accuracy measurement of issue 29 (minutes; not a test): run it by hand.
add_executable(calib_accuracy_study accuracy_study.cpp)
target_link_libraries(calib_accuracy_study PRIVATE tau::calib tau::kin)
tau_target_options(calib_accuracy_study)
