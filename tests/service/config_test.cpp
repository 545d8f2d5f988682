#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

#include "tau/service/config.hpp"

namespace {

using tau::service::ConfigError;
using tau::service::parse_config;
using tau::service::ServiceConfig;

std::string error_of(const std::string& text) {
  try {
    (void)parse_config(text, "controller.toml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

TEST(ServiceConfig, ShippedExampleParsesToTheDefaults) {
  std::ifstream in(TAU_EXAMPLE_CONFIG);
  ASSERT_TRUE(in) << TAU_EXAMPLE_CONFIG;
  std::stringstream text;
  text << in.rdbuf();
  const ServiceConfig sut = parse_config(text.str(), TAU_EXAMPLE_CONFIG);
  const ServiceConfig defaults;
  EXPECT_EQ(sut.interface, defaults.interface);
  EXPECT_EQ(sut.nodes, defaults.nodes);
  EXPECT_NEAR(sut.counts_per_rad, defaults.counts_per_rad, 0.01);
  EXPECT_EQ(sut.rate_hz, defaults.rate_hz);
  EXPECT_EQ(sut.rt_priority, defaults.rt_priority);
  EXPECT_EQ(sut.tpdo_timeout_cycles, defaults.tpdo_timeout_cycles);
  EXPECT_EQ(sut.heartbeat_timeout_ms, defaults.heartbeat_timeout_ms);
  EXPECT_EQ(sut.default_speed_m_s, defaults.default_speed_m_s);
  EXPECT_EQ(sut.max_accel_m_s2, defaults.max_accel_m_s2);
  EXPECT_EQ(sut.jerk_m_s3, defaults.jerk_m_s3);
  EXPECT_EQ(sut.state_rate_hz, defaults.state_rate_hz);
  EXPECT_EQ(sut.topic_prefix, defaults.topic_prefix);
}

TEST(ServiceConfig, ReadsEveryKind) {
  const ServiceConfig sut = parse_config(R"(
[can]
interface = "vcan3"
nodes = [4, 5, 6]
zero_offset_counts = [10, -20, 30]
[loop]
rate_hz = 250
cpu = 1
[robot]
geometry = "/etc/tau/geometry.toml"
[dds]
robot_id = 7
)",
                                         "t.toml");
  EXPECT_EQ(sut.interface, "vcan3");
  EXPECT_EQ(sut.nodes, (std::vector<std::uint8_t>{4, 5, 6}));
  EXPECT_EQ(sut.zero_offset_counts[1], -20);
  EXPECT_EQ(sut.rate_hz, 250.0);
  EXPECT_EQ(sut.cpu, 1);
  EXPECT_EQ(sut.geometry, "/etc/tau/geometry.toml");
  EXPECT_EQ(sut.robot_id, 7U);
}

TEST(ServiceConfig, ErrorsNameTheLineAndTheFix) {
  EXPECT_EQ(error_of("[can]\ninterfase = \"can0\"\n"),
            "controller.toml:2: unknown key 'interfase' in [can]");
  EXPECT_EQ(error_of("[servo]\nx = 1\n"),
            "controller.toml:1: unknown section 'servo' (expected [can], [loop], [robot], "
            "[motion] or [dds])");
  EXPECT_EQ(error_of("[loop]\n\nrate_hz = \"fast\"\n"),
            "controller.toml:3: [loop] rate_hz must be a finite number");
  EXPECT_EQ(error_of("[loop]\nrt_priority = 120\n"),
            "controller.toml:2: [loop] rt_priority must be an integer 0..99");
  EXPECT_EQ(error_of("[can]\nnodes = [1, 2, 200]\n"),
            "controller.toml:2: [can] nodes: node-IDs are 1..127");
  EXPECT_EQ(error_of("[loop]\nrate_hz = 2000\n"),
            "controller.toml: [loop] rate_hz must be 250 .. 1000");
  EXPECT_EQ(error_of("[can]\nnodes = [1, 1, 2]\n"),
            "controller.toml: [can] nodes: node-ID 1 appears twice");
  EXPECT_EQ(error_of("[can]\nnodes = [1, 2]\n"),
            "controller.toml: [can] nodes must list exactly three node-IDs (arms 1, 2, 3)");
  EXPECT_EQ(error_of("[motion]\ndefault_speed_m_s = 1.5\n"),
            "controller.toml: [motion] the defaults must not exceed max_speed_m_s / max_accel_m_s2");
  EXPECT_EQ(error_of("[motion]\njerk_m_s3 = 0.0\n"),
            "controller.toml: [motion] jerk_m_s3 must be 1 .. 10000 (m/s³; 10000 is close to no "
            "jerk limit)");
  EXPECT_NE(error_of("[can\n").find("controller.toml:1"), std::string::npos);
}

TEST(ServiceConfig, MissingFileIsAClearError) {
  try {
    (void)tau::service::load_config("/nonexistent/controller.toml");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/controller.toml: cannot open the configuration file");
  }
}

}  // namespace
