# tau-fake-drive: the fake CiA 402 drives as a process (thin CLI over tau::fake).
add_executable(tau-fake-drive main.cpp)
target_link_libraries(tau-fake-drive PRIVATE tau::cli tau::fake)
tau_target_options(tau-fake-drive)
install(TARGETS tau-fake-drive RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The fake drive's EDS (CiA 306), for masters and configuration tools that read one: generated
# from its object dictionary (Drive::build_od) at build time. Users take the file's path from
# the target: $<TARGET_PROPERTY:tau_fake_drive_eds,EDS_FILE> (and add_dependencies on it).
add_executable(tau-fake-drive-eds eds_main.cpp)
target_link_libraries(tau-fake-drive-eds PRIVATE tau::fake)
tau_target_options(tau-fake-drive-eds)
set(tau_fake_drive_eds_file ${PROJECT_BINARY_DIR}/share/tau/eds/tau-fake-drive.eds)
add_custom_command(OUTPUT ${tau_fake_drive_eds_file}
                   COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/share/tau/eds
                   COMMAND tau-fake-drive-eds ${tau_fake_drive_eds_file}
                   DEPENDS tau-fake-drive-eds
                   COMMENT "Generating tau-fake-drive.eds from the fake drive's object dictionary"
                   VERBATIM)
add_custom_target(tau_fake_drive_eds ALL DEPENDS ${tau_fake_drive_eds_file})
set_target_properties(tau_fake_drive_eds PROPERTIES EDS_FILE ${tau_fake_drive_eds_file})
install(FILES ${tau_fake_drive_eds_file} DESTINATION ${CMAKE_INSTALL_DATADIR}/tau/eds)
