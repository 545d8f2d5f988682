find_package(GTest REQUIRED)
include(GoogleTest)

set(TAU_VCAN_RUN "${PROJECT_SOURCE_DIR}/tools/vcan-run")

# Test support: the allocation counter (global operator new and, outside ASan, malloc hooks).
add_library(tau_test_support STATIC support/alloc_counter.cpp)
add_library(tau::test_support ALIAS tau_test_support)
target_include_directories(tau_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tau_test_support PUBLIC GTest::gtest)
tau_target_options(tau_test_support)

# One precompiled header for the test binaries (GoogleTest, Eigen and the standard headers
# most tests include), built once per tree and reused by every test target. A test translation
# unit compiles in about 30 % less time with it (measured side by side on the 2-core AMD EPYC
# VM: the asan preset's unit_tests 344 -> 258 s, the dev build 291 -> 272 s; clang gains the
# most). A target whose compile flags change what those headers mean (kin_rt_test:
# EIGEN_RUNTIME_NO_MALLOC, -UNDEBUG) passes NO_PCH.
option(TAU_TEST_PCH "Precompiled header for the test binaries" ON)
if(TAU_TEST_PCH)
  add_library(tau_test_pch OBJECT support/pch.cpp support/pch.c)
  target_link_libraries(tau_test_pch PRIVATE GTest::gtest Eigen3::Eigen)
  target_compile_features(tau_test_pch PRIVATE cxx_std_20)
  set(headers
    gtest/gtest.h Eigen/Core Eigen/Geometry Eigen/LU Eigen/SVD Eigen/Cholesky
    algorithm array chrono cmath cstdint cstdio cstdlib cstring filesystem fstream functional
    memory numbers optional random set sstream stdexcept string thread vector)
  list(TRANSFORM headers REPLACE "(.+)" "$<$<COMPILE_LANGUAGE:CXX>:<\\1$<ANGLE-R>>")
  # (A test target with C sources, e.g. the IDL's generated code, reuses a C header too.)
  target_precompile_headers(tau_test_pch PRIVATE ${headers} "$<$<COMPILE_LANGUAGE:C>:<stdint.h$<ANGLE-R>>")
  tau_target_options(tau_test_pch)
endif()
# tau_use_test_pch(TARGET): TARGET compiles with the tests' precompiled header.
function(tau_use_test_pch target)
  if(TAU_TEST_PCH)
    target_precompile_headers(${target} REUSE_FROM tau_test_pch)
  endif()
endfunction()

# tau_label_threads(TARGET LABELS): the labels LABELS (e.g. "unit;threads") for every test
# gtest_discover_tests found in TARGET, set when ctest reads the tests (gtest_discover_tests
# itself splits a list given in its PROPERTIES). Label `threads`: the tsan preset runs them.
function(tau_label_threads target labels)
  set(script "${CMAKE_CURRENT_BINARY_DIR}/${target}_labels.cmake")
  file(WRITE "${script}"
       "if(DEFINED ${target}_TESTS)\n"
       "  set_tests_properties(\${${target}_TESTS} PROPERTIES LABELS \"${labels}\")\n"
       "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
endfunction()

# tau_add_unit_test(NAME SOURCES ... [LIBS ...] [THREADS]): a gtest binary, each case a ctest
# test labelled `unit`. THREADS: its cases run more than one thread of ours (the rings, the loop
# thread, the table's workers): also labelled `threads`, which the tsan preset runs (.ci/run).
function(tau_add_unit_test name)
  cmake_parse_arguments(T "THREADS;NO_PCH" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} tau::test_support GTest::gtest_main)
  tau_target_options(${name})
  if(NOT T_NO_PCH)
    tau_use_test_pch(${name})
  endif()
  set_property(GLOBAL APPEND PROPERTY TAU_UNIT_TEST_TARGETS ${name})
  gtest_discover_tests(${name} PROPERTIES LABELS unit DISCOVERY_TIMEOUT 120)
  if(T_THREADS)
    tau_label_threads(${name} "unit;threads")
  endif()
endfunction()

# tau_add_vcan_test(NAME SOURCES ... [LIBS ...] [INTERFACES vcan0,vcan1] [TIMEOUT s]
#                   [ARGS ...]): a gtest binary that talks to real SocketCAN interfaces. The
# whole binary runs through tools/vcan-run (host namespace, UML or QEMU), label `vcan`.
function(tau_add_vcan_test name)
  cmake_parse_arguments(T "" "INTERFACES;TIMEOUT" "SOURCES;LIBS;ARGS" ${ARGN})
  if(NOT T_INTERFACES)
    set(T_INTERFACES vcan0)
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 240)
  endif()
  math(EXPR ctest_timeout "${T_TIMEOUT} + 90")
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} tau::test_support GTest::gtest_main)
  tau_target_options(${name})
  tau_use_test_pch(${name})
  add_test(NAME ${name}
           COMMAND ${TAU_VCAN_RUN} -i ${T_INTERFACES} -t ${T_TIMEOUT} --
                   $<TARGET_FILE:${name}> ${T_ARGS})
  # A guest (UML, or QEMU with two virtual CPUs) takes the machine: PROCESSORS 2 keeps
  # `ctest -j2` from running another test beside it, so timing checks stay meaningful.
  set_tests_properties(${name} PROPERTIES LABELS vcan TIMEOUT ${ctest_timeout} PROCESSORS 2)
endfunction()

# tau_add_benchmark(NAME SOURCES ... [LIBS ...]): a Google Benchmark binary (not a test:
# tests check correctness, benchmarks measure; tools/run-benchmarks runs them all, see the end).
function(tau_add_benchmark name)
  if(NOT TAU_BUILD_BENCHMARKS)
    return()
  endif()
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  find_package(benchmark REQUIRED)
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} benchmark::benchmark benchmark::benchmark_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_FUNCTION_LIST_DIR})
  tau_target_options(${name})
  set_property(GLOBAL APPEND PROPERTY TAU_BENCHMARKS ${name})
endfunction()

add_subdirectory(harness)
foreach(dir cli kin calib comp motion loop dds service drivers tools e2e fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# The target `unit_tests` builds what the `unit` label runs and nothing else: every unit test
# binary, the fuzz regression runners, and every executable of the product (controller/,
# drivers/, tools/), which the unit label's script tests run. The asan preset builds only it:
# the vcan, dds and e2e test binaries (120 s of compiler time under ASan) are never run there.
function(tau_collect_executables dir out)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  set(found "")
  foreach(t IN LISTS targets)
    get_target_property(type ${t} TYPE)
    if(type STREQUAL "EXECUTABLE")
      list(APPEND found ${t})
    endif()
  endforeach()
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub IN LISTS subdirs)
    tau_collect_executables(${sub} sub_found)
    list(APPEND found ${sub_found})
  endforeach()
  set(${out} ${found} PARENT_SCOPE)
endfunction()
set(tau_product_executables "")
foreach(dir controller drivers tools)
  tau_collect_executables(${PROJECT_SOURCE_DIR}/${dir} found)
  list(APPEND tau_product_executables ${found})
endforeach()
get_property(tau_unit_test_targets GLOBAL PROPERTY TAU_UNIT_TEST_TARGETS)
add_custom_target(unit_tests)
add_dependencies(unit_tests ${tau_unit_test_targets} ${tau_product_executables})

# Every benchmark: the target `benchmarks` builds them, benchmarks.txt in the build folder lists
# their binaries one a line (tools/run-benchmarks runs that list).
get_property(tau_benchmarks GLOBAL PROPERTY TAU_BENCHMARKS)
if(tau_benchmarks)
  add_custom_target(benchmarks)
  add_dependencies(benchmarks ${tau_benchmarks})
  set(tau_benchmark_files "")
  foreach(b IN LISTS tau_benchmarks)
    string(APPEND tau_benchmark_files "$<TARGET_FILE:${b}>\n")
  endforeach()
  file(GENERATE OUTPUT "${CMAKE_BINARY_DIR}/benchmarks.txt" CONTENT "${tau_benchmark_files}")
endif()
