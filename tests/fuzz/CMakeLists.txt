# Fuzz targets, one per outside input (tools/fuzz runs them; README "Fuzzing").
#
# With TAU_FUZZ (the `fuzz` preset, clang-14): each target is a libFuzzer binary fuzz_<name>
# (-fsanitize=fuzzer plus the preset's address,undefined). Otherwise each target is built as a
# plain regression runner fuzz_<name>_regress (regression_main.cpp) that feeds every file of
# corpus/<name>/ and regressions/<name>/ to the same LLVMFuzzerTestOneInput; it is a ctest test
# labelled `unit`, so the corpus and every crash input found stay tested without clang.
set(TAU_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})

if(TAU_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "TAU_FUZZ needs clang (libFuzzer): use the `fuzz` preset (clang++-14)")
endif()

# tau_add_fuzz_target(NAME SOURCES ... LIBS ...)
function(tau_add_fuzz_target name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  if(TAU_FUZZ)
    set(exe fuzz_${name})
    add_executable(${exe} ${T_SOURCES})
    target_compile_options(${exe} PRIVATE -fsanitize=fuzzer)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
    set_property(GLOBAL APPEND PROPERTY TAU_FUZZ_TARGETS ${exe})
  else()
    set(exe fuzz_${name}_regress)
    add_executable(${exe} ${T_SOURCES} ${TAU_FUZZ_DIR}/regression_main.cpp)
    add_test(NAME fuzz_${name}_regression
             COMMAND ${exe} ${TAU_FUZZ_DIR}/corpus/${name} ${TAU_FUZZ_DIR}/regressions/${name})
    set_tests_properties(fuzz_${name}_regression PROPERTIES LABELS unit TIMEOUT 300)
    set_property(GLOBAL APPEND PROPERTY TAU_UNIT_TEST_TARGETS ${exe})
  endif()
  # tests/ for the shared test doubles in tests/support/ (sim_bus.hpp), included as
  # "support/...", as the unit tests do; no other test folder is reached from here.
  target_include_directories(${exe} PRIVATE ${TAU_FUZZ_DIR} ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${exe} PRIVATE ${T_LIBS})
  target_compile_definitions(${exe} PRIVATE TAU_FUZZ_SOURCE_DIR="${TAU_FUZZ_DIR}")
  tau_target_options(${exe})
endfunction()

tau_add_fuzz_target(master SOURCES master_fuzz.cpp LIBS tau::canopen)
tau_add_fuzz_target(fake_drive SOURCES fake_drive_fuzz.cpp LIBS tau::fake)
tau_add_fuzz_target(command SOURCES command_fuzz.cpp LIBS tau::service)
tau_add_fuzz_target(config SOURCES config_fuzz.cpp LIBS tau::service tomlplusplus::tomlplusplus)
tau_add_fuzz_target(geometry SOURCES geometry_fuzz.cpp LIBS tau::kin)
tau_add_fuzz_target(measurements SOURCES measurements_fuzz.cpp LIBS tau::calib)
tau_add_fuzz_target(table SOURCES table_fuzz.cpp LIBS tau::comp tau::kin)

if(TAU_FUZZ)
  get_property(targets GLOBAL PROPERTY TAU_FUZZ_TARGETS)
  add_custom_target(fuzz_all DEPENDS ${targets})
endif()
