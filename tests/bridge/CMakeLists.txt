# DDS tests: real Cyclone DDS on loopback, unique topics per test, label dds.
add_executable(dds_bridge_test dds_bridge_test.cpp)
target_link_libraries(dds_bridge_test PRIVATE tau::bridge GTest::gtest_main)
tau_target_options(dds_bridge_test)
gtest_discover_tests(dds_bridge_test
  PROPERTIES LABELS dds
  ENVIRONMENT "CYCLONEDDS_URI=file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml"
  DISCOVERY_TIMEOUT 60)
