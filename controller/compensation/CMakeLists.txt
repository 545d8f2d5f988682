# tau::compensation — the precomputed correction table (generic) and its use with the
# kinematic model: exact nodes, compensated inverse for the loop.
add_library(tau_compensation table.cpp compensation.cpp)
add_library(tau::compensation ALIAS tau_compensation)
target_include_directories(tau_compensation PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_compensation PUBLIC cxx_std_20)
target_link_libraries(tau_compensation PUBLIC tau::kinematics Eigen3::Eigen PRIVATE Threads::Threads)
tau_target_options(tau_compensation)
