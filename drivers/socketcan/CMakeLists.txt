# SocketCAN raw endpoint (non-blocking, filters, error frames, drop counter, timestamps).
add_library(tau_socketcan STATIC socketcan.cpp)
add_library(tau::socketcan ALIAS tau_socketcan)
target_include_directories(tau_socketcan PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_socketcan PUBLIC cxx_std_20)
tau_target_options(tau_socketcan)
