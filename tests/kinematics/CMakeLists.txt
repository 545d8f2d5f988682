# Tests of tau::kinematics and the tau-kin CLI.
tau_add_unit_test(kinematics_test
  SOURCES params_test.cpp geometry_test.cpp nominal_test.cpp full_model_test.cpp
          allocation_test.cpp fast_atan2_test.cpp
  LIBS tau::kinematics)
target_compile_definitions(kinematics_test PRIVATE
  TAU_REF_TOML_PATH="${TAU_DATA_DIR_BUILD}/tau-ref-1.toml")

# The real-time functions again, against the library built with EIGEN_RUNTIME_NO_MALLOC.
tau_add_unit_test(kinematics_rt_test SOURCES rt_no_malloc_test.cpp LIBS tau_kinematics_rtcheck)

if(TARGET tau-kin)
  tau_add_unit_test(tau_kin_cli_test SOURCES tau_kin_cli_test.cpp
                    LIBS tau::kinematics tau::compensation)
  target_compile_definitions(tau_kin_cli_test PRIVATE TAU_KIN_EXE="$<TARGET_FILE:tau-kin>"
                             TAU_REF_TOML_PATH="${TAU_DATA_DIR_BUILD}/tau-ref-1.toml")
  add_dependencies(tau_kin_cli_test tau-kin)
endif()

tau_add_benchmark(kinematics_bench SOURCES kinematics_bench.cpp LIBS tau::kinematics)
