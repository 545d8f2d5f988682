# tau-kin: command-line front end of tau::kinematics (params, ik, fk, fk-full, jacobian, approx).
add_executable(tau-kin main.cpp)
target_link_libraries(tau-kin PRIVATE tau::kinematics tau::compensation)
tau_target_options(tau-kin)
install(TARGETS tau-kin RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
