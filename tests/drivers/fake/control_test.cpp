// The control-command parser shared by the control socket and `tau-fake-drive --inject`.
#include "tau/fake/control.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "tau/fake/runner.hpp"

namespace {

using tau::fake::ControlCommand;
using tau::fake::parse_control_command;

TEST(ControlCommand, ParsesEveryInjection) {
  ControlCommand c = parse_control_command("fault 2 0x2310 latched");
  EXPECT_EQ(c.kind, ControlCommand::Kind::kInject);
  EXPECT_EQ(c.node, 2);
  const auto* f = std::get_if<tau::fake::InjectFault>(&c.injection);
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->emcy_code, 0x2310);
  EXPECT_TRUE(f->latched);
  c = parse_control_command("fault all");
  EXPECT_EQ(c.node, 0);
  EXPECT_EQ(std::get<tau::fake::InjectFault>(c.injection).emcy_code, 0x1000);
  EXPECT_FALSE(std::get<tau::fake::InjectFault>(c.injection).latched);
  EXPECT_TRUE(std::holds_alternative<tau::fake::StopHeartbeat>(
      parse_control_command("no-heartbeat 1").injection));
  EXPECT_TRUE(
      std::holds_alternative<tau::fake::Silence>(parse_control_command("silence 1").injection));
  EXPECT_TRUE(std::holds_alternative<tau::fake::IgnoreTarget>(
      parse_control_command(" ignore-target  3\n").injection));
  EXPECT_EQ(
      std::get<tau::fake::DelayResponses>(parse_control_command("delay 1 25").injection).delay_ms,
      25U);
  EXPECT_TRUE(std::holds_alternative<tau::fake::SendMalformed>(
      parse_control_command("malformed 1").injection));
  EXPECT_EQ(std::get<tau::fake::DropOut>(parse_control_command("dropout 1 500").injection).off_ms,
            500U);
  EXPECT_EQ(std::get<tau::fake::DropOut>(parse_control_command("dropout 1").injection).off_ms, 0U);
  EXPECT_TRUE(std::holds_alternative<tau::fake::ClearInjections>(
      parse_control_command("clear 127").injection));
  c = parse_control_command("sto 2 on");
  EXPECT_EQ(c.node, 2);
  EXPECT_TRUE(std::get<tau::fake::SafeTorqueOff>(c.injection).active);
  c = parse_control_command("sto all off");
  EXPECT_EQ(c.node, 0);
  EXPECT_FALSE(std::get<tau::fake::SafeTorqueOff>(c.injection).active);
  EXPECT_EQ(parse_control_command("status").kind, ControlCommand::Kind::kStatus);
  EXPECT_EQ(parse_control_command("status 4").node, 4);
  EXPECT_EQ(parse_control_command("help").kind, ControlCommand::Kind::kHelp);
}

TEST(ControlCommand, RejectsBadInputWithAMessage) {
  auto message = [](const char* line) {
    try {
      (void)parse_control_command(line);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_EQ(message(""), "empty command: try 'help'");
  EXPECT_EQ(message("explode 1"), "unknown command 'explode': try 'help'");
  EXPECT_EQ(message("fault 0"), "bad node '0': expected a node-ID 1..127 or 'all'");
  EXPECT_EQ(message("fault 128"), "bad node '128': expected 0..127");
  EXPECT_EQ(message("fault 1 0x10000"), "bad EMCY code '10000': expected 0..65535");
  EXPECT_EQ(message("delay 1"), "usage: delay NODE MS");
  EXPECT_EQ(message("delay 1 x"), "bad delay (ms) 'x': expected 0..60000");
  EXPECT_EQ(message("silence"), "usage: silence NODE");
  EXPECT_EQ(message("sto 1"), "usage: sto NODE on|off");
  EXPECT_EQ(message("sto 1 yes"), "bad word 'yes': usage: sto NODE on|off");
  EXPECT_EQ(message("fault 1 0x10 sticky"),
            "bad word 'sticky': usage: fault NODE [CODE] [latched]");
}

TEST(StoredErrorOption, ParsesNodeAndCodeLists) {
  using tau::fake::parse_stored_errors;
  const auto all = parse_stored_errors("0x5530");
  ASSERT_EQ(all.size(), 1U);
  EXPECT_EQ(all[0].node, 0);
  EXPECT_EQ(all[0].code, 0x5530);
  const auto two = parse_stored_errors("2:0x3210,8720");
  ASSERT_EQ(two.size(), 2U);
  EXPECT_EQ(two[0].node, 2);
  EXPECT_EQ(two[0].code, 0x3210);
  EXPECT_EQ(two[1].node, 2);
  EXPECT_EQ(two[1].code, 8720);
  auto message = [](const char* text) {
    try {
      (void)parse_stored_errors(text);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_EQ(message("0"), "bad EMCY code '0': 0x0000 means no error");
  EXPECT_EQ(message("0x10000"), "bad EMCY code '10000': expected 0..65535");
  EXPECT_EQ(message("0:0x5530"), "bad node '0': expected a node-ID 1..127 or 'all'");
  EXPECT_EQ(message("1:0x5530,"), "bad EMCY code '': expected 0..65535");
}

TEST(ControlCommand, DescribesInjections) {
  EXPECT_EQ(tau::fake::describe(tau::fake::InjectFault{0x8611, true}), "fault 0x8611 latched");
  EXPECT_EQ(tau::fake::describe(tau::fake::DelayResponses{20}), "delay 20 ms");
  EXPECT_EQ(tau::fake::describe(tau::fake::DropOut{0}), "dropout until clear");
  EXPECT_EQ(tau::fake::describe(tau::fake::SafeTorqueOff{true}), "sto on");
  EXPECT_EQ(tau::fake::describe(tau::fake::SafeTorqueOff{false}), "sto off");
}

}  // namespace

namespace {

TEST(DriveBusConfig, RejectsBadNodeListsBeforeOpeningAnything) {
  auto message = [](std::vector<std::uint8_t> nodes, tau::fake::RunnerOptions o = {}) {
    try {
      tau::fake::DriveRunner bus("vcan0", std::move(nodes), std::move(o));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_EQ(message({}), "no node IDs given");
  EXPECT_EQ(message({1, 0}), "node ID 0 is outside 1..127");
  EXPECT_EQ(message({1, 200}), "node ID 200 is outside 1..127");
  EXPECT_EQ(message({2, 3, 2}), "node ID 2 given twice");
  tau::fake::RunnerOptions o;
  o.initial_positions_counts = {1, 2};
  EXPECT_EQ(message({1, 2, 3}, o), "2 initial positions for 3 nodes: give one per node or none");
  o = {};
  o.drive.motor.max_acceleration_counts_per_s2 = 0;
  EXPECT_EQ(message({1}, o).rfind("motor parameter 'max_acceleration_counts_per_s2'", 0), 0U);
  o = {};
  o.stored_errors = {{4, 0x5530}};
  EXPECT_EQ(message({1, 2}, o), "stored error for node 4, which is not simulated");
  o.stored_errors.assign(9, tau::fake::StoredError{0, 0x5530});
  EXPECT_EQ(message({1}, o), "node 1: more than 8 stored errors (the depth of 0x1003)");
  EXPECT_EQ(message({1, 2, 3}), "(accepted)");
  EXPECT_THROW(tau::fake::DriveRunner("", {1}), std::invalid_argument);
}

TEST(DriveBusConfig, CommandsBeforeStartAreReportedNotThrown) {
  tau::fake::DriveRunner sut("vcan0", {1});
  EXPECT_EQ(sut.command("status"), "error: bus not started");
  EXPECT_EQ(sut.command("fault 2").rfind("error: node 2 is not simulated", 0), 0U);
  EXPECT_EQ(sut.command("help"), std::string(tau::fake::control_help()));
  EXPECT_FALSE(sut.running());
}

}  // namespace
