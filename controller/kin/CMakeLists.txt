# tau::kin — geometry (TOML), nominal closed forms, full error model (kinematics.md).

# Embed the reference geometry so it is the default without any path at run time.
set(TAU_REF_TOML_FILE ${TAU_DATA_DIR_BUILD}/tau-ref-1.toml)
file(READ ${TAU_REF_TOML_FILE} TAU_REF_TOML)
if(TAU_REF_TOML MATCHES "\\)tau_ref_1_toml\"")
  message(FATAL_ERROR "tau-ref-1.toml must not contain the raw-string delimiter )tau_ref_1_toml\"")
endif()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${TAU_REF_TOML_FILE})
configure_file(reference_geometry.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/reference_geometry.cpp @ONLY)

add_library(tau_kin STATIC
  params.cpp
  hash.cpp
  geometry.cpp
  geometry_toml.cpp
  nominal.cpp
  full_model.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/reference_geometry.cpp)
add_library(tau::kin ALIAS tau_kin)
target_include_directories(tau_kin
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_features(tau_kin PUBLIC cxx_std_20)
target_link_libraries(tau_kin PUBLIC Eigen3::Eigen PRIVATE tomlplusplus::tomlplusplus)
set_target_properties(tau_kin PROPERTIES POSITION_INDEPENDENT_CODE ON)
tau_target_options(tau_kin)

install(FILES ${TAU_REF_TOML_FILE} DESTINATION ${CMAKE_INSTALL_DATADIR}/tau)

# The same library built with Eigen's run-time allocation check (EIGEN_RUNTIME_NO_MALLOC, with
# asserts on) for tests/kin: a forbidden heap allocation inside Eigen aborts the test.
if(TAU_BUILD_TESTS)
  get_target_property(tau_kin_sources tau_kin SOURCES)
  add_library(tau_kin_rtcheck STATIC ${tau_kin_sources})
  target_include_directories(tau_kin_rtcheck
    PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_features(tau_kin_rtcheck PUBLIC cxx_std_20)
  target_compile_definitions(tau_kin_rtcheck PUBLIC EIGEN_RUNTIME_NO_MALLOC)
  target_compile_options(tau_kin_rtcheck PUBLIC -UNDEBUG)
  target_link_libraries(tau_kin_rtcheck PUBLIC Eigen3::Eigen PRIVATE tomlplusplus::tomlplusplus)
  tau_target_options(tau_kin_rtcheck)
endif()
