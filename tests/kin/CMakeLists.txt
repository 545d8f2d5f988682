# Tests of tau::kin (the tau-kin CLI: tests/tools).
tau_add_unit_test(kin_test
  SOURCES params_test.cpp geometry_test.cpp nominal_test.cpp full_model_test.cpp
          allocation_test.cpp fast_atan2_test.cpp hash_test.cpp
  LIBS tau::kin)
target_compile_definitions(kin_test PRIVATE
  TAU_REF_TOML_PATH="${TAU_DATA_DIR_BUILD}/tau-ref-1.toml")

# The real-time functions again, against the library built with EIGEN_RUNTIME_NO_MALLOC.
tau_add_unit_test(kin_rt_test SOURCES rt_no_malloc_test.cpp LIBS tau_kin_rtcheck NO_PCH)

tau_add_benchmark(kin_bench SOURCES kin_bench.cpp LIBS tau::kin)
