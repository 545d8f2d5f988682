# tau::calib — identification Jacobian, SVD identifiability, error budget, simulated
# tracker data and Levenberg–Marquardt identification (paper §5–6).
add_library(tau_calib measurements.cpp identifiability.cpp levenberg_marquardt.cpp frame.cpp pose_selection.cpp
                            calibration.cpp verify.cpp)
add_library(tau::calib ALIAS tau_calib)
target_include_directories(tau_calib PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_calib PUBLIC cxx_std_20)
target_link_libraries(tau_calib PUBLIC tau::kin tau::comp Eigen3::Eigen)
tau_target_options(tau_calib)
