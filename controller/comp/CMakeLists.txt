# tau::comp — the precomputed correction table (generic) and its use with the
# kinematic model: exact nodes, compensated inverse for the loop.
add_library(tau_comp table.cpp compensation.cpp)
add_library(tau::comp ALIAS tau_comp)
target_include_directories(tau_comp PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(tau_comp PUBLIC cxx_std_20)
target_link_libraries(tau_comp PUBLIC tau::kin Eigen3::Eigen PRIVATE Threads::Threads)
tau_target_options(tau_comp)
