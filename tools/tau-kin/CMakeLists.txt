# tau-kin: command-line front end of tau::kin (params, ik, fk, fk-full, jacobian, approx).
add_executable(tau-kin main.cpp)
target_link_libraries(tau-kin PRIVATE tau::cli tau::kin tau::comp)
tau_target_options(tau-kin)
install(TARGETS tau-kin RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
