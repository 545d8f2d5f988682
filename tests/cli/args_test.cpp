#include "tau/cli/args.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace {

using tau::cli::Parsed;
using tau::cli::Parser;
using tau::cli::UsageError;

std::string error_of(Parser& p, const std::vector<std::string>& args) {
  try {
    (void)p.parse(args);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "(no error)";
}

// tau-controller's options (controller/service/main.cpp) as the parser's reference case.
struct ControllerOptions {
  std::string config, interface, geometry, table;
  std::optional<double> rate_hz;
  std::uint32_t domain = 0;
  std::uint32_t robot_id = 1;
  std::optional<int> rt_priority;
  bool check = false, print_config = false;
};

Parser controller_parser(ControllerOptions& o) {
  Parser p("tau-controller", "tau-controller [options]", "The TAU robot controller.");
  p.string("-c, --config", "FILE", o.config, "configuration file");
  p.string("-i, --interface", "NAME", o.interface, "CAN interface");
  p.number("--rate-hz", "HZ", o.rate_hz, "loop rate", 1.0, 10000.0);
  p.string("--geometry", "FILE", o.geometry, "geometry TOML");
  p.string("--table", "FILE", o.table, "compensation table");
  p.integer("--domain", "N", o.domain, 0, 232, "DDS domain");
  p.integer("--robot-id", "N", o.robot_id, 0, 4294967295LL, "robot id");
  p.integer("--rt-priority", "N", o.rt_priority, 1, 99, "SCHED_FIFO priority");
  p.flag("--check", o.check, "validate the configuration and exit");
  p.flag("--print-config", o.print_config, "print the effective configuration");
  return p;
}

TEST(CliParser, ControllerOptionsLongShortAndInline) {
  ControllerOptions o;
  Parser sut = controller_parser(o);
  const Parsed r = sut.parse({"-c", "/etc/tau.toml", "--interface=can1", "--rate-hz", "500",
                              "--domain", "232", "--robot-id", "4294967295", "--check"});
  EXPECT_FALSE(r.help);
  EXPECT_TRUE(r.positional.empty());
  EXPECT_EQ(o.config, "/etc/tau.toml");
  EXPECT_EQ(o.interface, "can1");
  EXPECT_EQ(o.rate_hz, 500.0);
  EXPECT_EQ(o.domain, 232U);
  EXPECT_EQ(o.robot_id, 4294967295U);
  EXPECT_FALSE(o.rt_priority.has_value());
  EXPECT_TRUE(o.check);
  EXPECT_FALSE(o.print_config);
  EXPECT_TRUE(sut.given("--config"));
  EXPECT_TRUE(sut.given("-c"));
  EXPECT_FALSE(sut.given("--table"));
}

TEST(CliParser, BadUsageNamesTheProblem) {
  ControllerOptions o;
  Parser sut = controller_parser(o);
  EXPECT_EQ(error_of(sut, {"--domain", "233"}), "--domain: '233' is not an integer in 0..232");
  EXPECT_EQ(error_of(sut, {"--robot-id", "-1"}),
            "--robot-id: '-1' is not an integer in 0..4294967295");
  EXPECT_EQ(error_of(sut, {"--rate-hz", "fast"}), "--rate-hz: 'fast' is not a number");
  EXPECT_EQ(error_of(sut, {"--rate-hz", "0"}), "--rate-hz: '0' is not a number in 1..10000");
  EXPECT_EQ(error_of(sut, {"--rate-hz", "inf"}), "--rate-hz: 'inf' must be a finite number");
  EXPECT_EQ(error_of(sut, {"--rate-hz", "1e400"}), "--rate-hz: '1e400' is out of range");
  EXPECT_EQ(error_of(sut, {"--config"}), "--config: missing value FILE");
  EXPECT_EQ(error_of(sut, {"--frobnicate"}), "unknown option '--frobnicate'");
  EXPECT_EQ(error_of(sut, {"--check=yes"}), "--check takes no value");
  EXPECT_EQ(error_of(sut, {"-c", "a", "--config", "b"}), "--config: given twice");
}

TEST(CliParser, UsageErrorPrintsOneLineAndReturnsTwo) {
  std::ostringstream err;
  const int rc =
      tau::cli::usage_error("tau-x", UsageError("--n: 'q' is not an integer in 1..3"), &err);
  EXPECT_EQ(rc, 2);
  EXPECT_EQ(err.str(), "tau-x: --n: 'q' is not an integer in 1..3 (see --help)\n");
}

TEST(CliParser, HelpWinsOverBadUsage) {
  ControllerOptions o;
  Parser sut = controller_parser(o);
  EXPECT_TRUE(sut.parse({"--domain", "999", "--bogus", "-h"}).help);
  EXPECT_EQ(o.domain, 0U);
  // After "--" it is a word like any other.
  EXPECT_EQ(error_of(sut, {"--bogus", "--", "-h"}), "unknown option '--bogus'");
}

TEST(CliParser, HelpIsGeneratedFromTheDeclarations) {
  ControllerOptions o;
  Parser sut = controller_parser(o);
  const Parsed r = sut.parse({"--domain", "7", "--help"});
  EXPECT_TRUE(r.help);
  EXPECT_EQ(o.domain, 0U) << "nothing applied with --help";
  const std::string text = sut.help();
  EXPECT_EQ(text.rfind("usage: tau-controller [options]\n\nThe TAU robot controller.\n", 0), 0U)
      << text;
  EXPECT_NE(text.find("  -c, --config FILE     configuration file\n"), std::string::npos) << text;
  EXPECT_NE(text.find("  --domain N            DDS domain\n"), std::string::npos) << text;
  EXPECT_NE(text.find("  -h, --help            show help\n"), std::string::npos) << text;
  sut.set_help("fixed\n");
  EXPECT_EQ(sut.help(), "fixed\n");
}

TEST(CliParser, PositionalWordsNegativeNumbersAndDoubleDash) {
  bool json = false;
  Parser sut("tau-x");
  sut.flag("--json", json);
  const Parsed r = sut.parse({"-0.5", "--json", "-", "--", "--json"});
  EXPECT_TRUE(json);
  EXPECT_EQ(r.positional, (std::vector<std::string>{"-0.5", "-", "--json"}));
}

TEST(CliParser, CommandsWithTheirOptionsAndArity) {
  bool paper = false;
  std::string geometry;
  std::vector<std::string> adds;
  Parser sut("tau-kin", "tau-kin COMMAND [ARGS]", "The model.");
  sut.command("ik", "X Y Z", 3, "inverse")
      .command("approx", "T1 T2 T3", tau::cli::kAnyArity, "approximation");
  sut.string("--geometry", "FILE", geometry, "geometry file");
  sut.option(
         "--add", "NAME=DELTA", [&](std::string_view v) { adds.emplace_back(v); }, "add")
      .repeatable();
  sut.flag("--paper", paper, "the paper's case").only_for({"approx"});

  const Parsed r = sut.parse({"--add", "a=1", "ik", "1", "-2", "3", "--add=b=2"});
  EXPECT_EQ(r.command, "ik");
  EXPECT_EQ(r.positional, (std::vector<std::string>{"1", "-2", "3"}));
  EXPECT_EQ(adds, (std::vector<std::string>{"a=1", "b=2"}));
  EXPECT_EQ(sut.parse({"approx", "--paper"}).command, "approx");
  EXPECT_TRUE(paper);

  EXPECT_EQ(error_of(sut, {"ik", "1", "2"}), "ik takes 3 arguments X Y Z, got 2");
  sut.command("params", "", 0, "the parameters");
  EXPECT_EQ(error_of(sut, {"params", "x"}), "params takes no arguments, got 1");
  EXPECT_EQ(error_of(sut, {"--paper", "ik", "1", "2", "3"}), "--paper is not an option of 'ik'");
  EXPECT_EQ(error_of(sut, {"wobble"}), "unknown command 'wobble'; commands: ik, approx, params");
  EXPECT_EQ(error_of(sut, {}), "missing command; commands: ik, approx, params");

  const Parsed help = sut.parse({"approx", "--help"});
  EXPECT_TRUE(help.help);
  EXPECT_EQ(help.command, "approx");
  const std::string text = sut.help("approx");
  EXPECT_EQ(text.rfind("usage: tau-kin approx T1 T2 T3 [options]\n\napproximation\n", 0), 0U)
      << text;
  EXPECT_NE(text.find("--paper"), std::string::npos);
  EXPECT_EQ(sut.help("ik").find("--paper"), std::string::npos);
  EXPECT_NE(sut.help().find("'tau-kin COMMAND --help' shows a command's options."),
            std::string::npos);
}

TEST(CliValues, Integers) {
  EXPECT_EQ(tau::cli::parse_integer("--n", "+42", 0, 100), 42);
  EXPECT_EQ(tau::cli::parse_integer("--n", "-3", -5, 5), -3);
  EXPECT_THROW((void)tau::cli::parse_integer("--n", "", 0, 1), UsageError);
  EXPECT_THROW((void)tau::cli::parse_integer("--n", "1.5", 0, 9), UsageError);
  EXPECT_THROW((void)tau::cli::parse_integer("--n", "99999999999999999999", 0, 9), UsageError);
}

TEST(CliValues, Lists) {
  EXPECT_EQ(tau::cli::parse_integer_list("--nodes", "1,3-5,9", 1, 127, true),
            (std::vector<long long>{1, 3, 4, 5, 9}));
  EXPECT_EQ(tau::cli::parse_integer_list("--pos", "-5,7", -10, 10),
            (std::vector<long long>{-5, 7}));
  try {
    (void)tau::cli::parse_integer_list("--nodes", "1,128", 1, 127, true);
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_STREQ(e.what(), "--nodes: '128' is not an integer in 1..127");
  }
  try {
    (void)tau::cli::parse_integer_list("--nodes", "5-3", 1, 127, true);
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_STREQ(e.what(), "--nodes: range '5-3' is backwards");
  }
  EXPECT_THROW((void)tau::cli::split_list("--nodes", "1,,2"), UsageError);
  EXPECT_THROW((void)tau::cli::split_list("--nodes", ""), UsageError);
}

}  // namespace
