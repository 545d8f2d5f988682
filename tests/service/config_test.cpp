#include "tau/service/config.hpp"

#include <gtest/gtest.h>
#include <toml++/toml.h>

#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

using tau::service::ConfigError;
using tau::service::parse_config;
using tau::service::print_config;
using tau::service::ServiceConfig;

std::string error_of(const std::string& text) {
  try {
    (void)parse_config(text, "controller.toml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

std::string read_file(const char* path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// "section.key" of every key in a TOML text.
std::set<std::string> keys_of(const std::string& text) {
  std::set<std::string> keys;
  const toml::table root = toml::parse(text);
  for (const auto& [section, node] : root) {
    for (const auto& [key, value] : *node.as_table()) {
      keys.insert(std::string(section.str()) + "." + std::string(key.str()));
    }
  }
  return keys;
}

TEST(ServiceConfig, DefaultsAreTheComponentsOwn) {
  const ServiceConfig sut;
  const tau::canopen::DriveConfig drive;
  ASSERT_EQ(sut.master.drives.size(), 3U);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(sut.master.drives[i].node_id, i + 1);
    EXPECT_EQ(sut.master.drives[i].following_error_window_counts,
              drive.following_error_window_counts);
    EXPECT_EQ(sut.master.drives[i].scale.counts_per_rad, drive.scale.counts_per_rad);
  }
  EXPECT_EQ(sut.controller.following_window_rad,
            tau::loop::ControllerConfig{}.following_window_rad);
  EXPECT_EQ(sut.dds.topic_prefix, tau::dds::BridgeConfig{}.topic_prefix);
  // What follows the 1 kHz default rate and the 50 Hz state rate.
  EXPECT_EQ(sut.master.cycle_period_ns, 1'000'000);
  EXPECT_DOUBLE_EQ(sut.controller.period_s, 0.001);
  EXPECT_EQ(sut.controller.snapshot_every, 20);
  EXPECT_NO_THROW(tau::service::validate(sut));
}

TEST(ServiceConfig, ShippedExampleIsThePrintedDefaults) {
  // The installed example is `tau-controller --print-config` of the defaults below a comment
  // header: every key, every default, every comment. Regenerate it when this fails.
  const std::string example = read_file(TAU_EXAMPLE_CONFIG);
  ASSERT_FALSE(example.empty()) << TAU_EXAMPLE_CONFIG;
  const std::size_t body = example.find("\n[");
  ASSERT_NE(body, std::string::npos);
  EXPECT_EQ(example.substr(body + 1), print_config(ServiceConfig{}));
  EXPECT_EQ(keys_of(example), keys_of(print_config(ServiceConfig{})));
  EXPECT_EQ(print_config(parse_config(example, TAU_EXAMPLE_CONFIG)), print_config(ServiceConfig{}));
}

TEST(ServiceConfig, PrintedConfigurationReadsBackUnchanged) {
  ServiceConfig c = parse_config(R"(
[can]
interface = "vcan3"
bitrate = 500000
drive_sync_supervision = false
[drives]
nodes = [4, 5, 6]
counts_per_rad = 20000000.5
zero_offset_counts = [10, -20, 30]
heartbeat_timeout_ms = 2000
[loop]
rate_hz = 250
following_window_rad = 0.03
[motion]
jerk_m_s3 = 35.5
[robot]
geometry = "/etc/tau/geometry \"A\".toml"
[dds]
robot_id = 7
state_rate_hz = 25
[rt]
priority = 20
cpu = 1
)",
                                 "t.toml");
  const std::string printed = print_config(c);
  const ServiceConfig back = parse_config(printed, "printed.toml");
  EXPECT_EQ(print_config(back), printed);
  EXPECT_EQ(back.interface, "vcan3");
  EXPECT_EQ(back.master.bitrate, 500000U);
  EXPECT_FALSE(back.master.drive_sync_supervision);
  EXPECT_EQ(back.master.drives[2].node_id, 6);
  EXPECT_EQ(back.master.drives[1].scale.counts_per_rad, 20000000.5);
  EXPECT_EQ(back.master.drives[1].scale.zero_offset_counts, -20);
  EXPECT_EQ(back.master.drives[0].heartbeat_timeout_ms, 2000);
  EXPECT_EQ(back.rate_hz, 250.0);
  EXPECT_EQ(back.master.cycle_period_ns, 4'000'000);
  EXPECT_DOUBLE_EQ(back.controller.period_s, 0.004);
  EXPECT_EQ(back.controller.snapshot_every, 10);
  EXPECT_EQ(back.controller.following_window_rad, 0.03);
  EXPECT_EQ(back.controller.default_limits.max_jerk_m_s3, 35.5);
  EXPECT_EQ(back.robot.geometry, "/etc/tau/geometry \"A\".toml");
  EXPECT_EQ(back.dds.robot_id, 7U);
  EXPECT_EQ(back.rt.fifo_priority, 20);
  EXPECT_EQ(back.rt.cpu, 1);
}

TEST(ServiceConfig, ErrorsNameTheLineAndTheFix) {
  EXPECT_EQ(error_of("[can]\ninterfase = \"can0\"\n"),
            "controller.toml:2: unknown key 'interfase' in [can]");
  EXPECT_EQ(error_of("[servo]\nx = 1\n"),
            "controller.toml:1: unknown section 'servo' (expected [can], [dds], [drives], [loop], "
            "[motion], [recorder], [robot], [rt], [stops])");
  EXPECT_EQ(error_of("[loop]\n\nrate_hz = \"fast\"\n"),
            "controller.toml:3: [loop] rate_hz must be a finite number");
  EXPECT_EQ(error_of("[rt]\npriority = 120\n"),
            "controller.toml:2: [rt] priority must be an integer 0 .. 99");
  EXPECT_EQ(error_of("[drives]\nnodes = [1, 2, 200]\n"),
            "controller.toml:2: [drives] nodes must be an integer 1 .. 127");
  EXPECT_EQ(error_of("[loop]\nrate_hz = 2000\n"),
            "controller.toml:2: [loop] rate_hz must be 250 .. 1000");
  EXPECT_EQ(error_of("[drives]\nnodes = [1, 1, 2]\n"),
            "controller.toml:2: [drives] nodes: node-ID 1 appears twice");
  EXPECT_EQ(error_of("[drives]\nnodes = [1, 2]\n"),
            "controller.toml:2: [drives] nodes must be an array of three (arms 1, 2, 3)");
  EXPECT_EQ(
      error_of("[motion]\ndefault_speed_m_s = 1.5\n"),
      "controller.toml: [motion] the defaults must not exceed max_speed_m_s / max_accel_m_s2");
  EXPECT_EQ(error_of("[motion]\njerk_m_s3 = 0.0\n"),
            "controller.toml:2: [motion] jerk_m_s3 must be 1 .. 10000 (m/s³; 10000 is close to "
            "no jerk limit)");
  EXPECT_EQ(error_of("[drives]\nfeedback_max_missed_syncs = 3\n"),
            "controller.toml:2: [drives] feedback_max_missed_syncs must be below [can] "
            "tpdo_timeout_cycles");
  // A check across two keys names the line of the first one set in the file.
  EXPECT_EQ(error_of("[can]\ntpdo_timeout_cycles = 1\n"),
            "controller.toml:2: [drives] feedback_max_missed_syncs must be below [can] "
            "tpdo_timeout_cycles");
  // The line of the key named, in whichever section (the defaults case above has none).
  EXPECT_EQ(error_of("[loop]\n[dds]\nstate_rate_hz = 5.0\n"),
            "controller.toml:3: [dds] state_rate_hz must be 10 .. [loop] rate_hz (the state "
            "topic offers a 100 ms deadline)");
  EXPECT_NE(error_of("[can\n").find("controller.toml:1"), std::string::npos);
}

TEST(ServiceConfig, TheFlightRecorderIsConfiguredAndChecked) {
  const tau::service::ServiceConfig d = tau::service::parse_config("", "controller.toml");
  EXPECT_EQ(d.recorder.seconds, 10.0);
  EXPECT_EQ(d.recorder.capacity(d.rate_hz), 10000U);
  EXPECT_EQ(d.recorder.after_fault_cycles(d.rate_hz), 500U);
  EXPECT_TRUE(d.recorder.directory.empty());
  const tau::service::ServiceConfig c = tau::service::parse_config(
      "[loop]\nrate_hz = 250\n[recorder]\nseconds = 4\nafter_fault_s = 0\n"
      "directory = \"/var/lib/tau\"\nkeep_files = 3\n",
      "controller.toml");
  EXPECT_EQ(c.recorder.capacity(c.rate_hz), 1000U);
  EXPECT_EQ(c.recorder.after_fault_cycles(c.rate_hz), 0U);
  EXPECT_EQ(c.recorder.directory, "/var/lib/tau");
  EXPECT_EQ(c.recorder.keep_files, 3);
  EXPECT_EQ(error_of("[recorder]\nseconds = 61\n"),
            "controller.toml:2: [recorder] seconds must be 0 .. 60");
  EXPECT_EQ(error_of("[recorder]\nseconds = 1\nafter_fault_s = 2\n"),
            "controller.toml:3: [recorder] after_fault_s must be 0 .. 5 and below seconds");
  EXPECT_EQ(error_of("[recorder]\ndirectory = \"flight\"\n"),
            "controller.toml:2: [recorder] directory must be an absolute path");
  EXPECT_EQ(error_of("[recorder]\nkeep_files = 0\n"),
            "controller.toml:2: [recorder] keep_files must be an integer 1 .. 10000");
  EXPECT_NO_THROW((void)tau::service::parse_config("[recorder]\nseconds = 0\n", "c.toml"));
}

TEST(ServiceConfig, KeysOfTheOldLayoutSayWhereTheyWent) {
  EXPECT_EQ(error_of("[can]\nnodes = [1, 2, 3]\n"),
            "controller.toml:2: unknown key 'nodes' in [can] (it is now [drives] nodes)");
  EXPECT_EQ(error_of("[loop]\nrt_priority = 80\n"),
            "controller.toml:2: unknown key 'rt_priority' in [loop] (it is now [rt] priority)");
}

TEST(ServiceConfig, ComponentChecksAreNamedBySection) {
  // The counts per radian are the master's to check (the TCP motion of one count).
  const std::string e = error_of("[drives]\ncounts_per_rad = 1000.0\n");
  EXPECT_EQ(e.rfind("controller.toml: [can]/[drives]: ", 0), 0U) << e;
  EXPECT_NE(e.find("counts_per_rad"), std::string::npos) << e;
  const std::string d = error_of("[dds]\ntopic_prefix = \"a b\"\n");
  EXPECT_EQ(d,
            "controller.toml: [dds]: topic prefix must be a non-empty name without spaces, "
            "not 'a b'");
}

// ---- --set SECTION.KEY=VALUE ------------------------------------------------------------------

std::string override_error_of(const std::string& argument) {
  try {
    tau::service::check_override(argument);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

std::string error_with(const std::string& text, const std::vector<std::string>& overrides) {
  try {
    (void)parse_config(text, "controller.toml", overrides);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

TEST(ServiceConfigOverride, ReplacesTheFilesValueBeforeTheChecks) {
  // The file alone would be refused (rate_hz above 1000); the override comes before the check.
  const ServiceConfig sut = parse_config("[loop]\nrate_hz = 2000\n[can]\ninterface = \"can0\"\n",
                                         "controller.toml", {"loop.rate_hz=500"});
  EXPECT_EQ(sut.rate_hz, 500.0);
  EXPECT_EQ(sut.master.cycle_period_ns, 2'000'000);  // the rates are applied after it
  EXPECT_EQ(sut.interface, "can0");
  EXPECT_NE(print_config(sut).find("\nrate_hz = 500.0 "), std::string::npos);
}

TEST(ServiceConfigOverride, ValuesAreTomlOrElseTheStringAsWritten) {
  const ServiceConfig sut =
      parse_config("", "controller.toml",
                   {"can.interface=vcan1", "dds.topic_prefix=\"cell_2\"", "drives.nodes=[4, 5, 6]",
                    "can.drive_sync_supervision=false", "rt.cpu=-1", "robot.table=/tmp/t.bin",
                    "robot.geometry=", "loop.max_catch_up_periods=9", "dds.identity='a\\b'"});
  EXPECT_EQ(sut.interface, "vcan1");  // a bare word: the string
  EXPECT_EQ(sut.dds.topic_prefix, "cell_2");
  EXPECT_EQ(sut.master.drives[0].node_id, 4);
  EXPECT_EQ(sut.master.drives[2].node_id, 6);
  EXPECT_FALSE(sut.master.drive_sync_supervision);
  EXPECT_EQ(sut.rt.cpu, -1);
  EXPECT_EQ(sut.robot.table, "/tmp/t.bin");
  EXPECT_EQ(sut.robot.geometry, "");                    // empty: the empty string
  EXPECT_EQ(sut.controller.max_catch_up_periods, 9.0);  // an integer for a number key
  EXPECT_EQ(sut.dds.security.identity, "a\\b");         // a TOML literal string
}

TEST(ServiceConfigOverride, TheLastOfTheSameKeyWins) {
  const ServiceConfig sut = parse_config("[rt]\npriority = 30\n", "controller.toml",
                                         {"rt.priority=10", "rt.priority=20"});
  EXPECT_EQ(sut.rt.fifo_priority, 20);
}

TEST(ServiceConfigOverride, MalformedArgumentsSayWhatIsExpected) {
  const std::string expected = ": expected SECTION.KEY=VALUE (e.g. loop.rate_hz=500)";
  EXPECT_EQ(override_error_of("loop.rate_hz"), "--set loop.rate_hz" + expected);
  EXPECT_EQ(override_error_of("rate_hz=500"), "--set rate_hz=500" + expected);
  EXPECT_EQ(override_error_of(".rate_hz=500"), "--set .rate_hz=500" + expected);
  EXPECT_EQ(override_error_of("loop.=500"), "--set loop.=500" + expected);
  EXPECT_EQ(override_error_of("=500"), "--set =500" + expected);
  const std::string quote = override_error_of("can.interface=\"vcan1");
  EXPECT_EQ(quote.rfind("--set can.interface=\"vcan1: '\"vcan1' is not a TOML value (", 0), 0U)
      << quote;
  const std::string array = override_error_of("drives.nodes=[1, 2");
  EXPECT_EQ(array.rfind("--set drives.nodes=[1, 2: '[1, 2' is not a TOML value (", 0), 0U) << array;
  EXPECT_EQ(override_error_of("loop.rate_hz=500\nfoo = 1"),
            "--set loop.rate_hz=500\nfoo = 1: VALUE must be one TOML value");
}

TEST(ServiceConfigOverride, UnknownSectionsAndKeysAreNamed) {
  EXPECT_EQ(override_error_of("servo.gain=1"),
            "--set servo.gain=1: unknown section 'servo' (expected [can], [dds], [drives], [loop], "
            "[motion], [recorder], [robot], [rt], [stops])");
  EXPECT_EQ(override_error_of("loop.rate=500"),
            "--set loop.rate=500: unknown key 'rate' in [loop]");
  EXPECT_EQ(override_error_of("loop.rt_priority=5"),
            "--set loop.rt_priority=5: unknown key 'rt_priority' in [loop] (it is now [rt] "
            "priority)");
  // The per-drive tables are the file's.
  EXPECT_EQ(override_error_of("drives.1.dcf=drive1.dcf"),
            "--set drives.1.dcf=drive1.dcf: unknown key '1.dcf' in [drives]");
}

TEST(ServiceConfigOverride, ValuesOfTheWrongTypeOrRangeAreNamed) {
  EXPECT_EQ(override_error_of("loop.rate_hz=fast"),
            "--set loop.rate_hz=fast: [loop] rate_hz must be a finite number");
  EXPECT_EQ(override_error_of("can.interface=5"),
            "--set can.interface=5: [can] interface must be a string");
  EXPECT_EQ(override_error_of("rt.priority=100"),
            "--set rt.priority=100: [rt] priority must be an integer 0 .. 99");
  EXPECT_EQ(override_error_of("rt.priority=2.5"),
            "--set rt.priority=2.5: [rt] priority must be an integer 0 .. 99");
  EXPECT_EQ(override_error_of("dds.security=yes"),
            "--set dds.security=yes: [dds] security must be true or false");
  EXPECT_EQ(override_error_of("drives.nodes=[1, 2]"),
            "--set drives.nodes=[1, 2]: [drives] nodes must be an array of three (arms 1, 2, 3)");
  EXPECT_EQ(override_error_of("loop.rate_hz=500"), "no error");
}

TEST(ServiceConfigOverride, ChecksOfTheWholeConfigurationNameTheArgument) {
  EXPECT_EQ(error_with("", {"loop.rate_hz=2000"}),
            "--set loop.rate_hz=2000: [loop] rate_hz must be 250 .. 1000");
  EXPECT_EQ(error_with("[drives]\nfeedback_max_missed_syncs = 3\n", {"can.tpdo_timeout_cycles=2"}),
            "controller.toml:2: [drives] feedback_max_missed_syncs must be below [can] "
            "tpdo_timeout_cycles");
  EXPECT_EQ(error_with("", {"drives.nodes=[1, 1, 2]"}),
            "--set drives.nodes=[1, 1, 2]: [drives] nodes: node-ID 1 appears twice");
  // The file's own errors still name the file.
  EXPECT_EQ(error_with("[loop]\nrate = 1\n", {"loop.rate_hz=500"}),
            "controller.toml:2: unknown key 'rate' in [loop]");
  EXPECT_EQ(error_with("", {"loop.rate=1"}), "--set loop.rate=1: unknown key 'rate' in [loop]");
}

TEST(ServiceConfig, MissingFileIsAClearError) {
  try {
    (void)tau::service::load_config("/nonexistent/controller.toml");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/controller.toml: cannot open the configuration file");
  }
}

// [drives] position_limit_margin_deg: the drives' own position limits (0x607D) come from the
// joint limits; a parameter that sets one too is refused while they do.
TEST(ServiceConfig, StopCategoriesAreReadAndTheOnesACauseMayNotHaveRefused) {
  using tau::loop::StopCategory;
  using tau::loop::StopCause;
  const ServiceConfig d = parse_config("", "t.toml");
  EXPECT_EQ(d.controller.stops[StopCause::kLinkLost], StopCategory::k2);
  EXPECT_EQ(d.controller.stops[StopCause::kShutdown], StopCategory::k1);
  EXPECT_EQ(d.controller.overrun_burst, 32);
  const ServiceConfig c = parse_config(
      "[loop]\noverrun_burst = 8\n[stops]\nlink_lost = 1\noverrun_burst = 0\n", "t.toml");
  EXPECT_EQ(c.controller.stops[StopCause::kLinkLost], StopCategory::k1);
  EXPECT_EQ(c.controller.stops[StopCause::kOverrunBurst], StopCategory::k0);
  EXPECT_EQ(c.controller.overrun_burst, 8);
  EXPECT_EQ(error_of("[stops]\n\ndrive_fault = 2\n"),
            "controller.toml:3: [loop]/[motion]/[stops]: [stops] drive_fault = 2: must be 0 (a "
            "drive in fault has no power stage the path could rely on)");
  EXPECT_EQ(error_of("[stops]\nlink_lost = 0\n"),
            "controller.toml:2: [loop]/[motion]/[stops]: [stops] link_lost = 0: must be 1 or 2 "
            "(the drives are sound: stop on the path; the cell decides whether power stays)");
  EXPECT_EQ(error_of("[stops]\nstop = 3\n"),
            "controller.toml:2: [stops] stop must be an integer 0 .. 2");
  EXPECT_EQ(error_of("[stops]\nheartbeat = 0\n"),
            "controller.toml:2: unknown key 'heartbeat' in [stops]");
  EXPECT_EQ(error_of("[loop]\noverrun_burst = 65\n"),
            "controller.toml:2: [loop] overrun_burst must be an integer 0 .. 64");
  // Printed with their categories and reasons, and read back.
  const std::string printed = print_config(c);
  EXPECT_NE(printed.find("link_lost = 1"), std::string::npos) << printed;
  EXPECT_NE(printed.find("only 0: a drive in fault"), std::string::npos) << printed;
  EXPECT_EQ(print_config(parse_config(printed, "printed.toml")), printed);
}

TEST(ServiceConfig, PositionLimitMarginAndTheParametersItOwns) {
  EXPECT_DOUBLE_EQ(parse_config("", "t.toml").position_limit_margin_deg, 2.0);
  EXPECT_DOUBLE_EQ(parse_config("[drives]\nposition_limit_margin_deg = 0.5\n", "t.toml")
                       .position_limit_margin_deg,
                   0.5);
  EXPECT_EQ(error_of("[drives]\nposition_limit_margin_deg = 31\n"),
            "controller.toml:2: [drives] position_limit_margin_deg must be at most 30 (negative: "
            "no limits written)");
  EXPECT_EQ(error_of("[drives.1.sdo]\n\"0x607D:1\" = -5000\n"),
            "controller.toml: [drives.1] 0x607D:1 (controller.toml:2) sets a position limit, and "
            "the master writes each "
            "drive's position limits from the joint limits ([drives] position_limit_margin_deg): "
            "remove it, or set position_limit_margin_deg negative to keep the drive's own");
  const ServiceConfig own = parse_config(
      "[drives]\nposition_limit_margin_deg = -1\n[drives.1.sdo]\n\"0x607D:1\" = -5000\n", "t.toml");
  ASSERT_EQ(own.master.drives[0].parameters.size(), 1U);
  EXPECT_EQ(own.master.drives[0].parameters[0].index, 0x607D);
}

// [drives.N]: the PDO mappings and the drive's own parameters, in the file's order.
TEST(ServiceConfig, PerDriveTablesGiveMappingsAndParametersInFileOrder) {
  const ServiceConfig c = parse_config(R"([drives]
write_pdo_mapping = false
position_limit_margin_deg = -1
[drives.2]
rpdo1 = ["0x607A", "0x6040"]
tpdo1 = ["0x6041", "0x6064", "0x6077"]
[drives.2.sdo]
0x6083 = 200000
"0x608F:1" = 4096
0x6081 = 100000
0x2001 = { value = -3, bytes = 2 }
"0x607D:0x02" = -5000
)",
                                       "t.toml");
  EXPECT_FALSE(c.master.write_pdo_mapping);
  const auto& d = c.master.drives[1];
  ASSERT_EQ(d.rpdo1.count, 2);
  EXPECT_EQ(d.rpdo1.entries[0].index, 0x607A);
  EXPECT_EQ(d.rpdo1.entries[0].bits, 32);
  EXPECT_EQ(d.rpdo1.entries[1].index, 0x6040);
  ASSERT_EQ(d.tpdo1.count, 3);
  EXPECT_EQ(d.tpdo1.entries[2].index, 0x6077);
  EXPECT_EQ(d.tpdo1.entries[2].bits, 16);
  ASSERT_EQ(d.parameters.size(), 5U);
  // File order, not the key order of the table.
  EXPECT_EQ(d.parameters[0].index, 0x6083);
  EXPECT_EQ(d.parameters[0].value, 200000U);
  EXPECT_EQ(d.parameters[0].size, 4);
  EXPECT_EQ(d.parameters[0].origin, "t.toml:8");
  EXPECT_EQ(d.parameters[1].index, 0x608F);
  EXPECT_EQ(d.parameters[1].subindex, 1);
  EXPECT_EQ(d.parameters[2].index, 0x6081);
  EXPECT_EQ(d.parameters[3].index, 0x2001);
  EXPECT_EQ(d.parameters[3].size, 2);
  EXPECT_EQ(d.parameters[3].value, 0xFFFDU);  // -3 on 16 bits
  EXPECT_EQ(d.parameters[4].subindex, 2);
  EXPECT_EQ(d.parameters[4].value, static_cast<std::uint32_t>(-5000));
  EXPECT_TRUE(c.master.drives[0].parameters.empty());
  // Printed and read back the same.
  const std::string printed = print_config(c);
  EXPECT_NE(printed.find("[drives.2.sdo]"), std::string::npos) << printed;
  const ServiceConfig back = parse_config(printed, "printed.toml");
  EXPECT_EQ(print_config(back), printed);
  ASSERT_EQ(back.master.drives[1].parameters.size(), 5U);
  EXPECT_EQ(back.master.drives[1].parameters[2].index, 0x6081);
  EXPECT_EQ(back.master.drives[1].rpdo1.entries[0].index, 0x607A);
}

TEST(ServiceConfig, PerDriveTableErrorsNameTheLine) {
  EXPECT_EQ(error_of("[drives.2]\nrpdo1 = [\"0x6040\", \"0x6071\"]\n"),
            "controller.toml:2: rpdo1: '0x6071' is not an object the master sends (one of 0x6040, "
            "0x607A, 0x60B1, 0x60B2, as strings)");
  EXPECT_EQ(error_of("[drives.1]\nrpdo1 = [\"0x607A\"]\n"),
            "controller.toml: [can]/[drives]: master config: drives[0].rpdo1 must carry 0x6040 "
            "(controlword) and 0x607A (target position) once each");
  EXPECT_EQ(error_of("[drives.1.sdo]\n0x2001 = 5\n"),
            "controller.toml:2: the size of 0x2001 is not known: give it as { value = .., bytes = "
            "1..4 } or name the drive's EDS/DCF with dcf =");
  EXPECT_EQ(error_of("[drives.1.sdo]\n0x6073 = 70000\n"),
            "controller.toml:2: 0x6073 must be an integer that fits in 2 bytes (-32768 .. 65535)");
  EXPECT_EQ(
      error_of("[drives.1.sdo]\nx6073 = 1\n"),
      "controller.toml:2: 'x6073' is not an object (\"0x6081\" or \"0x608F:1\", index in hex)");
  EXPECT_EQ(error_of("[drives.3.sdo]\n0x6065 = 1000\n"),
            "controller.toml: [can]/[drives]: master config: controller.toml:2: 0x6065:0 is "
            "written by the master itself (from its own settings); remove it here");
  EXPECT_EQ(error_of("[drives.4]\ntpdo1 = []\n"), "controller.toml:1: unknown key '4' in [drives]");
  // A float where an integer belongs is refused, even one no integer type holds (fuzz_config).
  EXPECT_EQ(error_of("[drives.1.sdo]\n0x6081 = 1.5e300\n"),
            "controller.toml:2: 0x6081 must be an integer that fits in 4 bytes (-2147483648 .. "
            "4294967295)");
  EXPECT_EQ(error_of("[drives.1.sdo]\n0x2001 = { value = 1, bytes = 2e300 }\n"),
            "controller.toml:2: 0x2001 bytes must be 1 .. 4 (expedited SDO)");
  EXPECT_EQ(error_of("[rt]\npriority = 1e300\n"),
            "controller.toml:2: [rt] priority must be an integer 0 .. 99");
  EXPECT_EQ(error_of("[drives.1]\ntpdo3 = []\n"),
            "controller.toml:2: unknown key 'tpdo3' in [drives.1] (expected dcf, rpdo1, tpdo1, "
            "tpdo2, sdo)");
}

// [drives.N] dcf: the drive's EDS (the fake drive's own) checks what the master writes; a DCF's
// ParameterValues go first, in the file's order, then [drives.N.sdo].
TEST(ServiceConfig, ADrivesFileChecksTheMastersWritesAndGivesItsParameters) {
  const std::string eds = TAU_FAKE_DRIVE_EDS;
  const ServiceConfig c =
      parse_config("[drives.1]\ndcf = \"" + eds + "\"\n[drives.1.sdo]\n0x6073 = 2000\n", "t.toml");
  EXPECT_EQ(c.drive_files[0], eds);
  ASSERT_EQ(c.master.drives[0].parameters.size(), 1U);  // an EDS has no ParameterValue
  EXPECT_EQ(c.master.drives[0].parameters[0].index, 0x6073);
  const std::string printed = print_config(c);
  EXPECT_EQ(print_config(parse_config(printed, "printed.toml")), printed);

  // A DCF made from it: two parameters, NodeID 2 for arm 2.
  std::string dcf = read_file(TAU_FAKE_DRIVE_EDS);
  const auto set = [&](const std::string& section, const std::string& value) {
    const std::size_t at = dcf.find("\n[" + section + "]\n");
    ASSERT_NE(at, std::string::npos) << section;
    dcf.insert(at + section.size() + 4, "ParameterValue=" + value + "\n");
  };
  set("6083", "250000");
  set("6081", "120000");
  dcf += "\n[DeviceComissioning]\nNodeID=2\nBaudrate=1000\n";
  const std::string path = ::testing::TempDir() + "tau-drive2.dcf";
  std::ofstream(path) << dcf;
  const ServiceConfig d =
      parse_config("[drives.2]\ndcf = \"" + path + "\"\n[drives.2.sdo]\n0x6073 = 1500\n", "t.toml");
  const auto& p = d.master.drives[1].parameters;
  ASSERT_EQ(p.size(), 3U);
  // In the order of the file's ParameterValue lines (0x6081 comes before 0x6083 there).
  EXPECT_EQ(p[0].index, 0x6081);
  EXPECT_EQ(p[0].value, 120000U);
  EXPECT_EQ(p[0].size, 4);
  EXPECT_EQ(p[0].origin.rfind(path + ":", 0), 0U) << p[0].origin;
  EXPECT_EQ(p[1].index, 0x6083);
  EXPECT_EQ(p[2].index, 0x6073);
  EXPECT_EQ(p[2].origin, "t.toml:4");
  // Printed: the file again, and only [drives.2.sdo]'s own entry.
  const std::string printed2 = print_config(d);
  EXPECT_EQ(print_config(parse_config(printed2, "printed.toml")), printed2);

  // A DCF for another node, or one whose value collides with the master's own.
  const std::string wrong_node = "[drives.1]\ndcf = \"" + path + "\"\n";
  EXPECT_NE(error_of(wrong_node).find("controller.toml:2: [drives.1] dcf " + path),
            std::string::npos)
      << error_of(wrong_node);
  set("6065", "1000");
  std::ofstream(path) << dcf;
  const std::string collide = error_of("[drives.2]\ndcf = \"" + path + "\"\n");
  EXPECT_NE(collide.find("[drives.2] dcf " + path + ":"), std::string::npos) << collide;
  EXPECT_NE(collide.find("6065"), std::string::npos) << collide;
  std::remove(path.c_str());
  EXPECT_NE(
      error_of("[drives.1]\ndcf = \"/nonexistent/x.eds\"\n").find("cannot open the EDS/DCF file"),
      std::string::npos);
}

}  // namespace

namespace {

// Issue 27: "mem:NAME" selects the in-memory bus with in-process fake drives; the name is
// required, and it is not held to a kernel interface name's 15 characters.
TEST(ServiceConfig, AMemInterfaceNeedsABusName) {
  EXPECT_EQ(parse_config("[can]\ninterface = \"mem:cell\"\n", "controller.toml").interface,
            "mem:cell");
  EXPECT_EQ(parse_config("", "controller.toml", {"can.interface=mem:a-long-bus-name-for-tests"})
                .interface,
            "mem:a-long-bus-name-for-tests");
  const std::string empty = error_of("[can]\ninterface = \"mem:\"\n");
  EXPECT_NE(empty.find("[can] interface \"mem:\" needs a bus name after \"mem:\" (e.g. "
                       "\"mem:cell\")"),
            std::string::npos)
      << empty;
  const std::string too_long = error_of("[can]\ninterface = \"vcan-much-too-long\"\n");
  EXPECT_NE(too_long.find("[can] interface must be 1..15 characters"), std::string::npos)
      << too_long;
}

}  // namespace
