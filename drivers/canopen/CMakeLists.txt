# tau::canopen — the pure CANopen / CiA 402 frame codecs (also used by the fake drive), the
# master with its parts (configuration check, SDO client and its typed error, configurator,
# supervision; the CiA 402 step is inline in its header), the bus budget and units.
add_library(tau_canopen STATIC
  frames.cpp
  bus_budget.cpp
  config.cpp
  drive_state.cpp
  sdo_error.cpp
  sdo_client.cpp
  configurator.cpp
  eds.cpp
  eds_check.cpp
  supervision.cpp
  master.cpp
  mem_bus.cpp)
add_library(tau::canopen ALIAS tau_canopen)
target_include_directories(tau_canopen PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_canopen PUBLIC cxx_std_20)
target_link_libraries(tau_canopen PUBLIC tau::can)
tau_target_options(tau_canopen)
