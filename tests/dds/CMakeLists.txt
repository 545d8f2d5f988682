# DDS tests: real Cyclone DDS on loopback, unique topics per test, label dds.
add_executable(dds_test dds_test.cpp)
target_link_libraries(dds_test PRIVATE tau::dds GTest::gtest_main)
tau_target_options(dds_test)
gtest_discover_tests(dds_test
  PROPERTIES LABELS dds
  ENVIRONMENT "CYCLONEDDS_URI=file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)
