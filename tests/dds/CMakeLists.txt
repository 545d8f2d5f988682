# The topic and partition names (no DDS needed).
tau_add_unit_test(dds_names_test SOURCES names_test.cpp LIBS tau::dds)

# DDS tests: real Cyclone DDS on loopback, unique topics per test, label dds.
add_executable(dds_test dds_test.cpp)
target_link_libraries(dds_test PRIVATE tau::cell_endpoint GTest::gtest_main)
tau_target_options(dds_test)
tau_use_test_pch(dds_test)
# Also `threads` (a writer thread of ours beside Cyclone's): the tsan preset runs it.
gtest_discover_tests(dds_test
  PROPERTIES LABELS dds
  ENVIRONMENT "CYCLONEDDS_URI=file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)
tau_label_threads(dds_test "dds;threads")

# DDS Security: the robot in the test, the cell / intruder / monitor in dds_security_peer (a
# second process: Cyclone does not run the security plugins between endpoints of one
# process); certificates made per test by tools/dds-certs.
add_executable(dds_security_peer security_peer.cpp)
target_link_libraries(dds_security_peer PRIVATE tau::cell_endpoint)
tau_target_options(dds_security_peer)
add_executable(dds_security_test security_test.cpp)
target_link_libraries(dds_security_test PRIVATE tau::cell_endpoint GTest::gtest_main)
target_compile_definitions(dds_security_test PRIVATE
  TAU_DDS_PEER="$<TARGET_FILE:dds_security_peer>"
  TAU_DDS_CERTS="${PROJECT_SOURCE_DIR}/tools/dds-certs"
  TAU_SECURE_XML="${PROJECT_SOURCE_DIR}/systemd/dds-security/cyclonedds-secure.xml")
add_dependencies(dds_security_test dds_security_peer)
tau_target_options(dds_security_test)
tau_use_test_pch(dds_security_test)
gtest_discover_tests(dds_security_test
  PROPERTIES LABELS dds TIMEOUT 120
  ENVIRONMENT "CYCLONEDDS_URI=file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)

# The cost of DDS Security on the state topic (tools/run-benchmarks runs it).
tau_add_benchmark(dds_security_bench SOURCES security_bench.cpp LIBS tau::cell_endpoint)
if(TARGET dds_security_bench)
  target_compile_definitions(dds_security_bench PRIVATE
    TAU_DDS_PEER="$<TARGET_FILE:dds_security_peer>"
    TAU_DDS_CERTS="${PROJECT_SOURCE_DIR}/tools/dds-certs"
    TAU_DDS_LOOPBACK_URI="file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml")
  add_dependencies(dds_security_bench dds_security_peer)
endif()

# The cell interface under load (issue 25): the real middleware and loop over ideal in-process
# drives behind Cyclone DDS on loopback; four mixed clients, a flooder, a monitor, a late joiner.
# Also `threads` (the loop, the middleware and the clients' threads): the tsan preset runs it.
add_executable(cell_load_test cell_load_test.cpp)
target_link_libraries(cell_load_test PRIVATE tau::service tau::cell_endpoint tau::test_support GTest::gtest_main)
tau_target_options(cell_load_test)
tau_use_test_pch(cell_load_test)
gtest_discover_tests(cell_load_test
  PROPERTIES LABELS dds RUN_SERIAL TRUE TIMEOUT 300
  ENVIRONMENT "CYCLONEDDS_URI=file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)
tau_label_threads(cell_load_test "dds;threads")

# The DDS Security files verified before the drives: each bad kind made from tools/dds-certs'
# files, refused by the check and by tau-controller --check; a real start stops before CAN.
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_executable(dds_security_check_test security_check_test.cpp)
target_link_libraries(dds_security_check_test PRIVATE tau::dds OpenSSL::Crypto GTest::gtest_main)
target_compile_definitions(dds_security_check_test PRIVATE
  TAU_DDS_CERTS="${PROJECT_SOURCE_DIR}/tools/dds-certs"
  TAU_CONTROLLER_BIN="$<TARGET_FILE:tau-controller>")
add_dependencies(dds_security_check_test tau-controller)
tau_target_options(dds_security_check_test)
tau_use_test_pch(dds_security_check_test)
gtest_discover_tests(dds_security_check_test
  PROPERTIES LABELS dds TIMEOUT 120
  ENVIRONMENT "CYCLONEDDS_URI=file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)
