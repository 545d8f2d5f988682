tau_add_unit_test(service_config_test SOURCES config_test.cpp LIBS tau::service tomlplusplus::tomlplusplus)
target_compile_definitions(service_config_test PRIVATE
  TAU_EXAMPLE_CONFIG="${PROJECT_SOURCE_DIR}/systemd/controller.toml")

add_test(NAME systemd_unit_verify
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_verify.sh
                 ${PROJECT_SOURCE_DIR}/systemd/tau-controller.service $<TARGET_FILE:tau-controller>)
set_tests_properties(systemd_unit_verify PROPERTIES LABELS unit TIMEOUT 60)

tau_add_unit_test(service_middleware_test SOURCES middleware_test.cpp LIBS tau::service)
