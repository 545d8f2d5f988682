# tau::cli — the command-line parser of tau-controller and of the tools.
add_library(tau_cli STATIC args.cpp)
add_library(tau::cli ALIAS tau_cli)
target_include_directories(tau_cli PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
target_compile_features(tau_cli PUBLIC cxx_std_20)
tau_target_options(tau_cli)
