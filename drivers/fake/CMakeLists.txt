# The fake CiA 402 drive: a pure, steppable drive model (tau::fake::Drive) and a runner that
# binds drives to a SocketCAN interface (tau::fake::DriveRunner). Used by tools/tau-fake-drive and
# in-process by the integration tests.
add_library(tau_fake STATIC
  src/motor_model.cpp
  src/object_dictionary.cpp
  src/eds_writer.cpp
  src/drive.cpp
  src/sdo_server.cpp
  src/cia402.cpp
  src/control.cpp
  src/runner.cpp)
add_library(tau::fake ALIAS tau_fake)
target_include_directories(tau_fake PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_fake PUBLIC cxx_std_20)
target_link_libraries(tau_fake PUBLIC tau::canopen tau::can PRIVATE Threads::Threads)
tau_target_options(tau_fake)
