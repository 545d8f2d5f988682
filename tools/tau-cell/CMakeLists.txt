add_executable(tau-cell main.cpp)
target_link_libraries(tau-cell PRIVATE tau::cli tau::dds)
tau_target_options(tau-cell)
install(TARGETS tau-cell RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
