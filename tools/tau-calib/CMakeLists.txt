add_executable(tau-calib main.cpp)
target_link_libraries(tau-calib PRIVATE tau::calibration tau::compensation tau::kinematics)
tau_target_options(tau-calib)
install(TARGETS tau-calib RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
