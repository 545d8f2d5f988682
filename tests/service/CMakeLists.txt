tau_add_unit_test(service_config_test SOURCES config_test.cpp LIBS tau::service tomlplusplus::tomlplusplus)
target_compile_definitions(service_config_test PRIVATE
  TAU_EXAMPLE_CONFIG="${PROJECT_SOURCE_DIR}/systemd/controller.toml")

add_test(NAME systemd_unit_verify
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_verify.sh
                 ${PROJECT_SOURCE_DIR}/systemd/tau-controller.service $<TARGET_FILE:tau-controller>)
set_tests_properties(systemd_unit_verify PROPERTIES LABELS unit TIMEOUT 60)

tau_add_unit_test(service_middleware_test SOURCES middleware_test.cpp LIBS tau::service)

# The cell interface over real Cyclone DDS on loopback (the loop in-process, ideal drives).
add_executable(cell_interface_test cell_interface_test.cpp)
target_link_libraries(cell_interface_test PRIVATE tau::service GTest::gtest_main)
tau_target_options(cell_interface_test)
gtest_discover_tests(cell_interface_test
  PROPERTIES LABELS dds RUN_SERIAL TRUE
  ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/dds/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)
