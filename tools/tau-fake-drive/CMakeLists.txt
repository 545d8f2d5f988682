# tau-fake-drive: the fake CiA 402 drives as a process (thin CLI over tau::fake).
add_executable(tau-fake-drive main.cpp)
target_link_libraries(tau-fake-drive PRIVATE tau::cli tau::fake)
tau_target_options(tau-fake-drive)
install(TARGETS tau-fake-drive RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
