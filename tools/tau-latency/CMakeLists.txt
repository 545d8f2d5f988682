# tau-latency: command-to-motion latency natively (tau-controller's parts on an in-memory CAN
# bus in one process, a cell client in another) against the DDS round trip; README
# "Command-to-motion latency". The arithmetic is a library of its own for its unit test.
add_library(tau_latency_core STATIC latency.cpp)
target_include_directories(tau_latency_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_features(tau_latency_core PUBLIC cxx_std_20)
tau_target_options(tau_latency_core)

add_executable(tau-latency main.cpp in_process_controller.cpp roles.cpp)
target_link_libraries(tau-latency PRIVATE tau_latency_core tau::service tau::fake tau::cli
                      tau::cell_endpoint)
tau_target_options(tau-latency)
