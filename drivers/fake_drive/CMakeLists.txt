# The fake CiA 402 drive: a pure, steppable drive model (tau::fake::Drive) and a runner that
# binds drives to a SocketCAN interface (tau::fake::DriveBus). Used by tools/tau-fake-drive and
# in-process by the integration tests.
add_library(tau_fake_drive STATIC
  src/motor_model.cpp
  src/object_dictionary.cpp
  src/drive.cpp
  src/control.cpp
  src/drive_bus.cpp)
add_library(tau::fake_drive ALIAS tau_fake_drive)
target_include_directories(tau_fake_drive PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_fake_drive PUBLIC cxx_std_20)
target_link_libraries(tau_fake_drive PUBLIC tau::canopen_frames tau::socketcan PRIVATE Threads::Threads)
tau_target_options(tau_fake_drive)
