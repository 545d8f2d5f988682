# The loop's controller (the orchestrator, controller*.cpp) and its parts, one file each.
add_library(tau_loop STATIC
  rt_setup.cpp
  config.cpp
  arm.cpp
  command_checks.cpp
  move_queue.cpp
  stream_follower.cpp
  velocity_follower.cpp
  fault_reset.cpp
  controller.cpp
  controller_commands.cpp
  controller_motion.cpp
  controller_stops.cpp
  stops.cpp)
add_library(tau::loop ALIAS tau_loop)
target_include_directories(tau_loop PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(tau_loop PUBLIC tau::kin tau::comp tau::motion Threads::Threads)
tau_target_options(tau_loop)
