# The service wiring: the only place that names both CANopen and DDS types.
add_library(tau_service STATIC config.cpp drive_tables.cpp drive_limits.cpp canopen_bus.cpp
            middleware.cpp loop_thread.cpp summary.cpp flight_recorder.cpp flight_dump.cpp)
add_library(tau::service ALIAS tau_service)
target_include_directories(tau_service PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(tau_service PUBLIC tau::loop tau::canopen tau::dds PRIVATE tau::fake tomlplusplus::tomlplusplus)
tau_target_options(tau_service)

add_executable(tau-controller main.cpp)
target_link_libraries(tau-controller PRIVATE tau::service tau::cli PkgConfig::SYSTEMD)
tau_target_options(tau-controller)
install(TARGETS tau-controller RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
