# tau-fake-drive: the fake CiA 402 drives as a process (thin CLI over tau::fake).
add_executable(tau-fake-drive main.cpp)
target_link_libraries(tau-fake-drive PRIVATE tau::cli tau::fake)
tau_target_options(tau-fake-drive)
install(TARGETS tau-fake-drive RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The fake drive's EDS (CiA 306), for masters and configuration tools that read one.
install(FILES ${PROJECT_SOURCE_DIR}/drivers/fake/tau-fake-drive.eds
        DESTINATION ${CMAKE_INSTALL_DATADIR}/tau/eds)
