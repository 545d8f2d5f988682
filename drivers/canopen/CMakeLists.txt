# Pure CANopen / CiA 402 frame codecs (no I/O): used by the master and by the fake drive.
add_library(tau_canopen_frames STATIC frames.cpp)
add_library(tau::canopen_frames ALIAS tau_canopen_frames)
target_include_directories(tau_canopen_frames PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_canopen_frames PUBLIC cxx_std_20)
tau_target_options(tau_canopen_frames)

# CANopen master + CiA 402 CSP driver, bus budget, units.
add_library(tau_canopen STATIC master.cpp bus_budget.cpp)
add_library(tau::canopen ALIAS tau_canopen)
target_include_directories(tau_canopen PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(tau_canopen PUBLIC tau::canopen_frames tau::socketcan)
tau_target_options(tau_canopen)
