# SocketCAN raw endpoint (non-blocking, filters, error frames, drop counter, timestamps) and
# the interface's link kind and bit timing (rtnetlink).
add_library(tau_can STATIC socketcan.cpp link_info.cpp)
add_library(tau::can ALIAS tau_can)
target_include_directories(tau_can PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_can PUBLIC cxx_std_20)
tau_target_options(tau_can)
