# tau::calibration — identification Jacobian, SVD identifiability, error budget, simulated
# tracker data and Levenberg–Marquardt identification (paper §5–6).
add_library(tau_calibration measurements.cpp identifiability.cpp levenberg_marquardt.cpp
                            calibration.cpp)
add_library(tau::calibration ALIAS tau_calibration)
target_include_directories(tau_calibration PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_calibration PUBLIC cxx_std_20)
target_link_libraries(tau_calibration PUBLIC tau::kinematics Eigen3::Eigen PRIVATE tau::compensation)
tau_target_options(tau_calibration)
