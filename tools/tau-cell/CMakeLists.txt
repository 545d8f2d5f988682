# tau::cell_endpoint: the cell's side of the cell interface (CellEndpoint), the DDS endpoint of
# tau-cell and of the tests' cell clients; the robot's side is tau::dds.
add_library(tau_cell_endpoint STATIC endpoint.cpp)
add_library(tau::cell_endpoint ALIAS tau_cell_endpoint)
target_include_directories(tau_cell_endpoint PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(tau_cell_endpoint PUBLIC tau::dds)
tau_target_options(tau_cell_endpoint)

# tau-cell: the cell controller's command line over DDS. The parts without DDS traffic (the
# command line, the stream file, the printed forms, the watch screen) are a library of their
# own, so tests/tools/tau_cell_test.cpp tests them.
add_library(tau_cell_core STATIC request.cpp csv.cpp format.cpp view.cpp zero.cpp)
target_include_directories(tau_cell_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
# zero.cpp reads the controller's configuration as tau-controller does (tau::service).
target_link_libraries(tau_cell_core PUBLIC tau::cli tau::dds tau::canopen PRIVATE tau::service)
tau_target_options(tau_cell_core)

add_executable(tau-cell main.cpp session.cpp motion.cpp monitor.cpp zero_cmd.cpp)
target_link_libraries(tau-cell PRIVATE tau_cell_core tau::cli tau::cell_endpoint)
tau_target_options(tau-cell)
install(TARGETS tau-cell RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
