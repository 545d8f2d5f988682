add_executable(tau-calib main.cpp held_out.cpp plots.cpp poses.cpp tracker_frame.cpp)
target_link_libraries(tau-calib PRIVATE tau::calib tau::cli tau::comp tau::kin)
tau_target_options(tau-calib)
install(TARGETS tau-calib RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
