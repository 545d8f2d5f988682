// tau-cell's parts without DDS traffic (tools/tau-cell, library tau_cell_core): the command
// line and which options each command takes, the stream file with its file:line errors, the
// printed forms (state, events, record rows), the event gap check and the watch screen.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "tau-cell/csv.hpp"
#include "tau-cell/format.hpp"
#include "tau-cell/request.hpp"
#include "tau-cell/view.hpp"
#include "tau/cli/args.hpp"

namespace {

using tau::cell::parse_request;
using tau::cell::Request;
using tau::cell::StreamFileError;
using tau::cell::StreamPoint;
using tau::cell::Verb;

std::string usage_error_of(const std::vector<std::string>& args) {
  try {
    (void)parse_request(args);
  } catch (const tau::cli::UsageError& e) {
    return e.what();
  }
  return "(no error)";
}

// ---- the command line ---------------------------------------------------------------------------

TEST(TauCellRequest, MoveFillsTheMoveToCommand) {
  const Request r =
      parse_request({"move", "1.25", "0.3", "-0.15", "--speed", "0.3", "--accel", "2", "--wait"});
  EXPECT_EQ(r.verb, Verb::kMove);
  EXPECT_TRUE(r.sends_command);
  EXPECT_EQ(r.command.kind, tau_msg_COMMAND_MOVE_TO);
  EXPECT_DOUBLE_EQ(r.command.target[0], 1.25);
  EXPECT_DOUBLE_EQ(r.command.target[1], 0.3);
  EXPECT_DOUBLE_EQ(r.command.target[2], -0.15);
  EXPECT_DOUBLE_EQ(r.command.max_speed, 0.3);
  EXPECT_DOUBLE_EQ(r.command.max_accel, 2.0);
  EXPECT_TRUE(r.options.wait);
  ASSERT_TRUE(r.at_rest.has_value());
  EXPECT_EQ(*r.at_rest, tau_msg_MODE_HOLDING);
}

TEST(TauCellRequest, EveryCommandSendsItsKind) {
  struct Case {
    std::vector<std::string> args;
    std::int32_t kind;
    std::optional<std::int32_t> at_rest;
  };
  const std::vector<Case> cases = {
      {{"enable"}, tau_msg_COMMAND_ENABLE, tau_msg_MODE_HOLDING},
      {{"disable"}, tau_msg_COMMAND_DISABLE, tau_msg_MODE_DISABLED},
      {{"stop"}, tau_msg_COMMAND_STOP, tau_msg_MODE_HOLDING},
      {{"reset"}, tau_msg_COMMAND_FAULT_RESET, tau_msg_MODE_DISABLED},
      {{"move-joints", "0.1", "-0.2", "0.3"}, tau_msg_COMMAND_MOVE_JOINTS, tau_msg_MODE_HOLDING},
      {{"jog", "0", "0.05", "0"}, tau_msg_COMMAND_JOG, tau_msg_MODE_HOLDING},
      {{"override", "0.5"}, tau_msg_COMMAND_SET_OVERRIDE, std::nullopt},
      {{"cancel", "42"}, tau_msg_COMMAND_CANCEL, std::nullopt},
      {{"dump"}, tau_msg_COMMAND_DUMP, std::nullopt},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args.front());
    const Request r = parse_request(c.args);
    EXPECT_TRUE(r.sends_command);
    EXPECT_EQ(r.command.kind, c.kind);
    EXPECT_EQ(r.at_rest, c.at_rest);
  }
}

TEST(TauCellRequest, CommandFieldsOfJointsJogOverrideCancel) {
  const Request joints = parse_request({"move-joints", "0.1", "-0.2", "0.3", "--speed", "1.5"});
  EXPECT_DOUBLE_EQ(joints.command.target[1], -0.2);
  EXPECT_DOUBLE_EQ(joints.command.max_speed, 1.5);  // rad/s for a joint move

  const Request jog = parse_request({"jog", "0", "0.05", "-0.01", "--for", "2.5"});
  EXPECT_DOUBLE_EQ(jog.command.target[1], 0.05);
  EXPECT_DOUBLE_EQ(jog.command.target[2], -0.01);
  EXPECT_DOUBLE_EQ(jog.command.timeout_s, tau::cell::kJogTimeoutS);
  EXPECT_DOUBLE_EQ(jog.command.timeout_s, 0.2);
  EXPECT_DOUBLE_EQ(jog.options.jog_for_s, 2.5);
  EXPECT_DOUBLE_EQ(parse_request({"jog", "0", "0", "0"}).options.jog_for_s, 1.0);  // default

  EXPECT_DOUBLE_EQ(parse_request({"override", "0.25"}).command.fraction, 0.25);
  EXPECT_DOUBLE_EQ(parse_request({"override", "0"}).command.fraction, 0.0);
  EXPECT_DOUBLE_EQ(parse_request({"override", "1"}).command.fraction, 1.0);
  EXPECT_EQ(parse_request({"cancel", "1712345678901234"}).command.ref_seq, 1712345678901234ULL);
}

TEST(TauCellRequest, ReadersAndFiles) {
  const Request wait = parse_request({"wait", "streaming"});
  EXPECT_EQ(wait.verb, Verb::kWait);
  EXPECT_FALSE(wait.sends_command);
  EXPECT_EQ(wait.wait_for, tau_msg_MODE_STREAMING);

  const Request stream = parse_request({"stream", "path.csv", "--from-here"});
  EXPECT_EQ(stream.verb, Verb::kStream);
  EXPECT_EQ(stream.file, "path.csv");
  EXPECT_TRUE(stream.options.from_here);
  EXPECT_FALSE(stream.sends_command);  // STREAM_START / STOP are sent by the stream itself

  const Request record = parse_request({"record", "out.csv", "--force", "--timeout", "5"});
  EXPECT_EQ(record.verb, Verb::kRecord);
  EXPECT_EQ(record.file, "out.csv");
  EXPECT_TRUE(record.options.force);

  EXPECT_EQ(parse_request({"state", "--count", "3"}).options.count, 3);
  EXPECT_EQ(parse_request({"override", "0.5", "--repeat", "200"}).options.repeat, 200);
  EXPECT_EQ(parse_request({"enable"}).options.repeat, 1);
  EXPECT_EQ(usage_error_of({"state", "--repeat", "2"}), "--repeat is not an option of 'state'");
  EXPECT_EQ(usage_error_of({"enable", "--repeat", "2", "--wait"}),
            "--repeat and --wait exclude each other");
  EXPECT_NE(usage_error_of({"stop", "--repeat", "0"}), "");
  EXPECT_EQ(parse_request({"watch", "--json"}).verb, Verb::kWatch);
  EXPECT_EQ(parse_request({"events"}).verb, Verb::kEvents);
}

TEST(TauCellRequest, ConnectionOptions) {
  const Request r = parse_request(
      {"state", "--domain", "7", "--robot-id", "3", "--prefix", "cellA", "--client-id", "99"});
  EXPECT_EQ(r.options.config.domain_id, 7U);
  EXPECT_EQ(r.options.config.robot_id, 3U);
  EXPECT_EQ(r.options.config.topic_prefix, "cellA");
  EXPECT_EQ(r.options.config.client_id, 99U);
  EXPECT_EQ(parse_request({"state"}).options.config.client_id, 0U);  // picked by the endpoint
}

TEST(TauCellRequest, SecurityOptions) {
  EXPECT_FALSE(parse_request({"state"}).options.config.security.enabled);
  const Request cell = parse_request({"enable", "--security", "certs"});
  EXPECT_TRUE(cell.options.config.security.enabled);
  EXPECT_EQ(cell.options.config.security.dir, "certs");
  EXPECT_EQ(cell.options.config.security.identity, "cell");
  const Request monitor =
      parse_request({"watch", "--security", "/etc/tau/dds", "--identity", "monitor"});
  EXPECT_EQ(monitor.options.config.security.dir, "/etc/tau/dds");
  EXPECT_EQ(monitor.options.config.security.identity, "monitor");
  EXPECT_EQ(usage_error_of({"state", "--identity", "monitor"}), "--identity needs --security DIR");
  EXPECT_EQ(usage_error_of({"state", "--security", ""}), "--security needs a directory");
  EXPECT_EQ(usage_error_of({"state", "--security", "certs", "--identity", "../cell"})
                .rfind("--identity: security identity must be a file name", 0),
            0U);
}

TEST(TauCellRequest, OptionsOfAnotherCommandAreRefused) {
  EXPECT_EQ(usage_error_of({"stop", "--speed", "0.1"}), "--speed is not an option of 'stop'");
  EXPECT_EQ(usage_error_of({"move", "1", "0", "0", "--count", "2"}),
            "--count is not an option of 'move'");
  EXPECT_EQ(usage_error_of({"jog", "0", "0", "0", "--speed", "1"}),
            "--speed is not an option of 'jog'");
  EXPECT_EQ(usage_error_of({"move", "1", "0", "0", "--for", "2"}),
            "--for is not an option of 'move'");
  EXPECT_EQ(usage_error_of({"state", "--wait"}), "--wait is not an option of 'state'");
  EXPECT_EQ(usage_error_of({"override", "0.5", "--wait"}), "--wait is not an option of 'override'");
  EXPECT_EQ(usage_error_of({"stream", "p.csv", "--wait"}), "--wait is not an option of 'stream'");
  EXPECT_EQ(usage_error_of({"move", "1", "0", "0", "--from-here"}),
            "--from-here is not an option of 'move'");
  EXPECT_EQ(usage_error_of({"stream", "p.csv", "--force"}), "--force is not an option of 'stream'");
  EXPECT_EQ(usage_error_of({"record", "r.csv", "--json"}), "--json is not an option of 'record'");
  EXPECT_EQ(usage_error_of({"state", "--diagnostics", "d.csv"}),
            "--diagnostics is not an option of 'state'");
  EXPECT_EQ(usage_error_of({"record", "r.csv", "--diagnostics", "r.csv"}),
            "record: --diagnostics needs a file name other than FILE.csv");
  EXPECT_EQ(
      parse_request({"record", "r.csv", "--diagnostics", "d.csv"}).options.diagnostics_file.value_or(""),
      "d.csv");
  EXPECT_EQ(usage_error_of({"events", "--count", "3"}), "--count is not an option of 'events'");
  EXPECT_EQ(usage_error_of({"enable", "--accel", "1"}), "--accel is not an option of 'enable'");
  // ...and accepted where they apply.
  EXPECT_EQ(
      usage_error_of({"move-joints", "0", "0", "0", "--speed", "1", "--accel", "2", "--wait"}),
      "(no error)");
  EXPECT_EQ(usage_error_of({"jog", "0", "0", "0", "--for", "3", "--wait", "--json"}), "(no error)");
  EXPECT_EQ(usage_error_of({"reset", "--wait", "--timeout", "2"}), "(no error)");
}

TEST(TauCellRequest, BadCommandsAndValues) {
  EXPECT_EQ(usage_error_of({}).rfind("missing command; commands: enable, disable", 0), 0U);
  EXPECT_EQ(usage_error_of({"fly"}).rfind("unknown command 'fly'; commands: ", 0), 0U);
  EXPECT_EQ(usage_error_of({"move", "1", "2"}), "move takes 3 arguments X Y Z, got 2");
  EXPECT_EQ(usage_error_of({"stop", "now"}), "stop takes no arguments, got 1");
  EXPECT_EQ(usage_error_of({"move", "1", "nan", "0"}), "move Y: 'nan' must be a finite number");
  EXPECT_EQ(usage_error_of({"jog", "x", "0", "0"}), "jog VX: 'x' is not a number");
  EXPECT_EQ(usage_error_of({"move-joints", "0", "0", "inf"}),
            "move-joints T3: 'inf' must be a finite number");
  EXPECT_EQ(usage_error_of({"override", "1.5"}), "override F: '1.5' is not a number in 0..1");
  EXPECT_EQ(usage_error_of({"override", "-0.1"}), "override F: '-0.1' is not a number in 0..1");
  EXPECT_EQ(usage_error_of({"cancel", "0"}),
            "cancel SEQ: '0' is not an integer in 1..9223372036854775807");
  EXPECT_EQ(usage_error_of({"wait", "running"}),
            "unknown mode 'running' (disabled, enabling, holding, moving, stopping, fault, "
            "jogging, streaming)");
  EXPECT_EQ(usage_error_of({"move", "1", "0", "0", "--speed", "-1"}),
            "--speed: '-1' is not a number >= 0");
  EXPECT_EQ(usage_error_of({"jog", "0", "0", "0", "--for", "0"}), "--for must be 0 < S <= 600");
  EXPECT_EQ(usage_error_of({"state", "--timeout", "0"}), "--timeout must be 0 < S <= 3600");
  EXPECT_EQ(usage_error_of({"state", "--timeout", "3601"}), "--timeout must be 0 < S <= 3600");
  EXPECT_EQ(usage_error_of({"state", "--client-id", "0"}),
            "--client-id: '0' is not an integer in 1..4294967295");
  EXPECT_EQ(usage_error_of({"state", "--prefix", ""}), "--prefix must not be empty");
  EXPECT_EQ(usage_error_of({"stream", ""}), "stream: FILE.csv must not be empty");
}

TEST(TauCellRequest, HelpWinsAndDescribesTheInterface) {
  const Request r = parse_request({"stop", "--speed", "1", "--help"});
  EXPECT_TRUE(r.help);
  const std::string help = tau::cell::help_text();
  for (const char* word :
       {"enable",      "disable",      "stop",       "reset",           "move X Y Z",
        "move-joints", "jog VX VY VZ", "override F", "cancel SEQ",      "stream FILE.csv",
        "state",       "wait MODE",    "watch",      "record FILE.csv", "events",
        "--for",       "--from-here",  "--force",    "--client-id",     "exit status"}) {
    EXPECT_NE(help.find(word), std::string::npos) << word;
  }
  // The link supervision consequence of a move without --wait is spelled out.
  EXPECT_NE(help.find("without --wait returns right after the"), std::string::npos);
  EXPECT_NE(help.find("the robot stops after the link timeout"), std::string::npos);
  EXPECT_NE(help.find("\"busy: <reason>\""), std::string::npos);
}

TEST(TauCellRequest, RunTime) {
  EXPECT_EQ(tau::cell::run_time_s(parse_request({"state"})), tau::cell::kDefaultTimeoutS);
  EXPECT_EQ(tau::cell::run_time_s(parse_request({"move", "1", "0", "0", "--timeout", "2.5"})), 2.5);
  // The observers run until Ctrl-C unless told otherwise.
  EXPECT_FALSE(tau::cell::run_time_s(parse_request({"watch"})).has_value());
  EXPECT_FALSE(tau::cell::run_time_s(parse_request({"record", "r.csv"})).has_value());
  EXPECT_FALSE(tau::cell::run_time_s(parse_request({"events"})).has_value());
  EXPECT_EQ(tau::cell::run_time_s(parse_request({"events", "--timeout", "3"})), 3.0);
}

// The verbs that send nothing run as a DDS monitor (the `monitor` identity is enough for them);
// every other verb sends commands, setpoints or heartbeats.
TEST(TauCellRequest, OnlyTheVerbsThatSendNothingRunAsAMonitor) {
  using tau::cell::sends_nothing;
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"state"}, {"status"}, {"wait", "holding"}, {"watch"}, {"record", "r.csv"},
           {"events"}}) {
    EXPECT_TRUE(sends_nothing(parse_request(args).verb)) << args[0];
  }
  for (const auto& args : std::vector<std::vector<std::string>>{{"enable"},
                                                                {"disable"},
                                                                {"stop"},
                                                                {"reset"},
                                                                {"move", "1.3", "0", "0"},
                                                                {"move-joints", "0", "0", "0"},
                                                                {"jog", "0.01", "0", "0"},
                                                                {"override", "0.5"},
                                                                {"cancel", "7"},
                                                                {"dump"},
                                                                {"stream", "p.csv"},
                                                                {"shell"}}) {
    EXPECT_FALSE(sends_nothing(parse_request(args).verb)) << args[0];
  }
}

// ---- the stream file ----------------------------------------------------------------------------

std::vector<StreamPoint> parse(const std::string& text) {
  std::istringstream in(text);
  return tau::cell::parse_stream_csv(in, "path.csv");
}

std::string stream_error_of(const std::string& text, int* line = nullptr) {
  try {
    (void)parse(text);
  } catch (const StreamFileError& e) {
    if (line != nullptr) *line = e.line();
    return e.what();
  }
  return "(no error)";
}

TEST(TauCellStreamFile, ParsesPointsWithCommentsBlanksSpacesAndCrlf) {
  const std::vector<StreamPoint> pts = parse(
      "# a path\n"
      "\n"
      "t,x,y,z\r\n"
      "0, 1.35, 0, 0  # start at home\n"
      "   \n"
      "0.004,1.3504,0.0001,-0.0002\r\n"
      "# a comment line\n"
      "+0.008 , 1.3508 , 0.0002 , -0.0004\n");
  ASSERT_EQ(pts.size(), 3U);
  EXPECT_EQ(pts[0].line, 4);
  EXPECT_EQ(pts[1].line, 6);
  EXPECT_EQ(pts[2].line, 8);
  EXPECT_DOUBLE_EQ(pts[0].p[0], 1.35);
  EXPECT_DOUBLE_EQ(pts[1].t_s, 0.004);
  EXPECT_DOUBLE_EQ(pts[1].p[2], -0.0002);
  EXPECT_DOUBLE_EQ(pts[2].t_s, 0.008);
  EXPECT_DOUBLE_EQ(pts[2].p[1], 0.0002);
  EXPECT_DOUBLE_EQ(tau::cell::stream_duration_s(pts), 0.008);
}

TEST(TauCellStreamFile, LargestStep) {
  const std::vector<StreamPoint> pts =
      parse("t,x,y,z\n0,1,0,0\n0.004,1,0,0\n0.054,1,0,0\n0.058,1,0,0\n");
  const tau::cell::StreamGap g = tau::cell::stream_max_gap(pts);
  EXPECT_NEAR(g.gap_s, 0.05, 1e-12);
  EXPECT_EQ(g.after, 2U);
  EXPECT_EQ(pts[g.after].line, 4);
  EXPECT_EQ(tau::cell::stream_max_gap(parse("t,x,y,z\n0,1,0,0\n")).gap_s, 0.0);
}

TEST(TauCellStreamFile, BadLinesNameFileAndLine) {
  int line = 0;
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,1,0,0\n0.01,1,0\n", &line),
            "path.csv:3: expected 4 values t,x,y,z, got 3");
  EXPECT_EQ(line, 3);
  EXPECT_EQ(stream_error_of("# c\nt,x,y,z\n\n0,1,0,0\n0.01,1,0,0,5\n", &line),
            "path.csv:5: expected 4 values t,x,y,z, got 5");
  EXPECT_EQ(line, 5);
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,1,0,0\n0.01,abc,0,0\n", &line),
            "path.csv:3: x: 'abc' is not a number");
  EXPECT_EQ(line, 3);
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,1,,0\n"), "path.csv:2: y: '' is not a number");
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,1,0,1e999\n"), "path.csv:2: z: '1e999' is out of range");
}

TEST(TauCellStreamFile, NanAndInfinityAreRefused) {
  int line = 0;
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,1,0,0\n0.01,1,nan,0\n", &line),
            "path.csv:3: y: 'nan' must be a finite number");
  EXPECT_EQ(line, 3);
  EXPECT_EQ(stream_error_of("t,x,y,z\nNaN,1,0,0\n"),
            "path.csv:2: t: 'NaN' must be a finite number");
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,-inf,0,0\n"),
            "path.csv:2: x: '-inf' must be a finite number");
}

TEST(TauCellStreamFile, TimesMustStrictlyIncrease) {
  int line = 0;
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,1,0,0\n# same time\n0,1,0,0\n", &line),
            "path.csv:4: t 0 is not after the previous point's t 0 (line 2): times must strictly "
            "increase");
  EXPECT_EQ(line, 4);
  EXPECT_EQ(stream_error_of("t,x,y,z\n0,1,0,0\n0.02,1,0,0\n0.01,1,0,0\n", &line),
            "path.csv:4: t 0.01 is not after the previous point's t 0.02 (line 3): times must "
            "strictly increase");
  EXPECT_EQ(line, 4);
  // Any start time is fine (the stream plays relative to its first point).
  EXPECT_EQ(parse("t,x,y,z\n-1,1,0,0\n-0.99,1,0,0\n").size(), 2U);
}

TEST(TauCellStreamFile, HeaderAndEmptyFiles) {
  int line = -1;
  EXPECT_EQ(stream_error_of("0,1,0,0\n0.01,1,0,0\n", &line),
            "path.csv:1: expected the header line t,x,y,z, got '0,1,0,0'");
  EXPECT_EQ(line, 1);
  EXPECT_EQ(stream_error_of("# only\n\ntime,x,y,z\n", &line),
            "path.csv:3: expected the header line t,x,y,z, got 'time,x,y,z'");
  EXPECT_EQ(line, 3);
  EXPECT_EQ(stream_error_of("", &line),
            "path.csv: empty: expected the header line t,x,y,z and points");
  EXPECT_EQ(line, 0);
  EXPECT_EQ(stream_error_of("# nothing\n\n"),
            "path.csv: empty: expected the header line t,x,y,z and points");
  EXPECT_EQ(stream_error_of("t,x,y,z\n# no points\n"), "path.csv: no points after the header");
  // The header with spaces and a comment is fine.
  EXPECT_EQ(parse(" t , x , y , z # header\n0,1,0,0\n").size(), 1U);
}

TEST(TauCellStreamFile, ReadsAFileAndSaysWhenItCannot) {
  const auto dir = std::filesystem::temp_directory_path();
  const std::string path =
      (dir / ("tau_cell_test_" + std::to_string(::getpid()) + ".csv")).string();
  {
    std::ofstream out(path);
    out << "t,x,y,z\n0,1.35,0,0\n0.01,1.351,0,0\n0.01,1.352,0,0\n";
  }
  try {
    (void)tau::cell::read_stream_file(path);
    ADD_FAILURE() << "no error";
  } catch (const StreamFileError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ":4: t 0.01 is not after", 0), 0U) << e.what();
    EXPECT_EQ(e.line(), 4);
  }
  std::filesystem::remove(path);
  try {
    (void)tau::cell::read_stream_file(path);
    ADD_FAILURE() << "no error";
  } catch (const StreamFileError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": cannot open: No such file or directory");
  }
}

TEST(TauCellStreamFile, FromHereShiftsTheWholePath) {
  std::vector<StreamPoint> pts = parse("t,x,y,z\n0,1,0,0\n0.01,1.01,0.02,-0.03\n");
  const double here[3] = {1.35, 0.1, -0.2};
  tau::cell::shift_to_start(pts, here);
  EXPECT_DOUBLE_EQ(pts[0].p[0], 1.35);
  EXPECT_DOUBLE_EQ(pts[0].p[1], 0.1);
  EXPECT_DOUBLE_EQ(pts[0].p[2], -0.2);
  EXPECT_NEAR(pts[1].p[0], 1.36, 1e-12);
  EXPECT_NEAR(pts[1].p[1], 0.12, 1e-12);
  EXPECT_NEAR(pts[1].p[2], -0.23, 1e-12);
  EXPECT_DOUBLE_EQ(pts[1].t_s, 0.01);  // times unchanged
}

// ---- printed forms
// -------------------------------------------------------------------------------

tau_msg_RobotState sample_state() {
  tau_msg_RobotState s{};
  s.cycle = 1234;
  s.stamp_ns = 987654321;
  s.mode = tau_msg_MODE_JOGGING;
  s.tcp_command_m[0] = 1.35;
  s.tcp_actual_m[0] = std::nan("");
  s.joint_command_rad[2] = -0.5;
  s.drive_state[0] = 0x1237;
  s.fault_code = 0x01810000;
  std::snprintf(s.fault_text, sizeof s.fault_text, "node 1: \"EMCY\"\n");
  s.motion_owner = 77;
  s.active_seq = 5000;
  s.queue_length = 2;
  s.speed_override = 0.5;
  s.client_count = 1;
  s.clients[0].client_id = 77;
  s.clients[0].commands = 10;
  s.clients[0].rejected = 3;
  s.clients[0].busy = 1;
  s.clients[0].last_seq = 5001;
  return s;
}

TEST(TauCellFormat, JsonEscapes) {
  EXPECT_EQ(tau::cell::json_escape("a\"b\\c\nd\te\x01"), "a\\\"b\\\\c\\nd\\te\\u0001");
}

TEST(TauCellFormat, StateJsonHasTheNewFieldsNullsAndEscapes) {
  const std::string j = tau::cell::state_json(sample_state());
  EXPECT_EQ(j.front(), '{');
  EXPECT_EQ(j.back(), '}');
  EXPECT_NE(j.find("\"mode\":\"jogging\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"tcp_actual\":[null,0.000000000,0.000000000]"), std::string::npos) << j;
  EXPECT_NE(j.find("\"fault_text\":\"node 1: \\\"EMCY\\\"\\n\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"fault_code\":25231360"), std::string::npos) << j;
  EXPECT_NE(j.find("\"motion_owner\":77,\"active_seq\":5000,\"queue_length\":2"), std::string::npos)
      << j;
  EXPECT_NE(j.find("\"speed_override\":0.500000000"), std::string::npos) << j;
  EXPECT_NE(j.find("\"clients\":[{\"client_id\":77,\"commands\":10,\"rejected\":3,\"busy\":1,"
                   "\"last_seq\":5001}]"),
            std::string::npos)
      << j;
  EXPECT_EQ(j.find('\n'), std::string::npos);
}

TEST(TauCellFormat, StateTextNamesModeFaultOwnerAndClients) {
  const std::string t = tau::cell::state_text(sample_state());
  EXPECT_NE(t.find("mode jogging"), std::string::npos) << t;
  EXPECT_NE(t.find("(0x01810000)"), std::string::npos) << t;
  EXPECT_NE(t.find("owner 77, active seq 5000, 2 queued, override 0.500"), std::string::npos) << t;
  EXPECT_NE(t.find("client 77"), std::string::npos) << t;
  EXPECT_NE(t.find("3 rejected (1 busy)"), std::string::npos) << t;
  EXPECT_NE(t.find("stop         category 0"), std::string::npos) << t;  // zero-initialised: 0
  tau_msg_RobotState none = sample_state();
  none.stop_category = tau_msg_STOP_NONE;
  EXPECT_EQ(tau::cell::state_text(none).find("stop "), std::string::npos);
  EXPECT_NE(tau::cell::state_json(none).find("\"stop_category\":-1"), std::string::npos);
}

TEST(TauCellFormat, EventText) {
  tau_msg_Event e{};
  e.stop_category = tau_msg_STOP_NONE;
  e.number = 12;
  e.kind = tau_msg_EVENT_STREAM_ENDED;
  e.mode = tau_msg_MODE_STOPPING;
  e.client_id = 7;
  e.seq = 99;
  std::snprintf(e.text, sizeof e.text, "stream starved");
  EXPECT_EQ(tau::cell::event_text(e),
            "#12 stream_ended  mode=stopping  client=7  seq=99  stream starved");
  e.kind = tau_msg_EVENT_FAULT;
  e.code = 0xF0000002;
  e.client_id = 0;
  e.seq = 0;
  EXPECT_EQ(tau::cell::event_text(e), "#12 fault  mode=stopping  code=0xf0000002  stream starved");
  e.stop_category = 0;  // a fault: category 0
  EXPECT_EQ(tau::cell::event_text(e),
            "#12 fault  mode=stopping  stop=0  code=0xf0000002  stream starved");
  EXPECT_NE(tau::cell::event_json(e).find("\"stop_category\":0"), std::string::npos);
  e.kind = tau_msg_EVENT_STOP;
  EXPECT_EQ(tau::cell::event_text(e).rfind("#12 stop  mode=stopping  stop=0", 0), 0U);
  e.kind = 42;  // a kind from a newer controller
  EXPECT_EQ(tau::cell::event_text(e).rfind("#12 unknown", 0), 0U);
  const std::string j = tau::cell::event_json(e);
  EXPECT_NE(j.find("\"kind\":\"unknown\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"code\":4026531842"), std::string::npos) << j;
}

TEST(TauCellFormat, RecordRowsMatchTheHeader) {
  const std::string header = tau::cell::record_header();
  EXPECT_EQ(header.rfind("stamp_ns,cycle,mode,tcp_command_x,", 0), 0U);
  EXPECT_NE(header.find("joint_actual_3,fault_code"), std::string::npos);
  const std::string row = tau::cell::record_row(sample_state());
  auto commas = [](const std::string& s) { return std::count(s.begin(), s.end(), ','); };
  EXPECT_EQ(commas(header), 15);
  EXPECT_EQ(commas(row), commas(header));
  EXPECT_EQ(row.rfind("987654321,1234,jogging,1.350000000,", 0), 0U) << row;
  EXPECT_NE(row.find(",-0.500000000,"), std::string::npos) << row;
  EXPECT_EQ(row.substr(row.size() - 11), ",0x01810000");
}

TEST(TauCellFormat, DiagnosticsRowsMatchTheHeader) {
  tau_msg_Diagnostics d{};
  d.stamp_ns = 5'000'000'000;
  d.cycles = 1250;
  d.latency_p99_ns = 81'000;
  d.can_tx_frames = 5000;
  d.bus_load_percent = 12.5;
  d.drives[2].emcy_count = 7;
  const std::string header = tau::cell::diagnostics_header();
  const std::string row = tau::cell::diagnostics_row(d);
  auto commas = [](const std::string& s) { return std::count(s.begin(), s.end(), ','); };
  EXPECT_EQ(commas(header), 24);
  EXPECT_EQ(commas(row), commas(header)) << row;
  EXPECT_EQ(row.rfind("5000000000,1250,0,81000,", 0), 0U) << row;
  EXPECT_NE(row.find(",5000,0,0,0,0,0,12.500,"), std::string::npos) << row;
  EXPECT_EQ(row.substr(row.size() - 6), ",0,0,7");
}

TEST(TauCellFormat, StatusTextAndJson) {
  tau_msg_Status s{};
  s.stop_category = tau_msg_STOP_NONE;
  s.mode = tau_msg_MODE_FAULT;
  s.fault_code = 0x02018611;
  s.fault_node = 2;
  s.fault_event = 805;
  s.last_event = 885;
  std::snprintf(s.fault_text, sizeof s.fault_text, "node 2: EMCY 0x8611");
  EXPECT_EQ(tau::cell::status_text(s),
            "mode=fault  fault=0x02018611 node=2 (event #805)  node 2: EMCY 0x8611  owner=-  "
            "last event #885");
  const std::string j = tau::cell::status_json(s);
  EXPECT_NE(j.find("\"mode\":\"fault\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"fault_code\":33654289,\"fault_node\":2"), std::string::npos) << j;
  EXPECT_NE(j.find("\"fault_event\":805"), std::string::npos) << j;
  s = tau_msg_Status{};
  s.stop_category = tau_msg_STOP_NONE;
  s.mode = tau_msg_MODE_MOVING;
  s.motion_owner = 7;
  s.active_seq = 42;
  EXPECT_EQ(tau::cell::status_text(s), "mode=moving  owner=7 seq=42  last event #0");
  s.mode = tau_msg_MODE_HOLDING;
  s.stop_category = 2;
  EXPECT_EQ(tau::cell::status_text(s), "mode=holding  owner=7 seq=42  stop=2  last event #0");
  EXPECT_NE(tau::cell::status_json(s).find("\"stop_category\":2"), std::string::npos);
}

TEST(TauCellFormat, EventGapsCountLostEvents) {
  tau::cell::EventGaps gaps;
  EXPECT_EQ(gaps.see(5).lost, 0U);  // the first seen: history may start anywhere
  EXPECT_EQ(gaps.see(6).lost, 0U);
  const auto seen = gaps.see(9);
  EXPECT_EQ(seen.lost, 2U);
  EXPECT_FALSE(seen.restarted);
  EXPECT_EQ(gaps.see(10).lost, 0U);
  EXPECT_EQ(gaps.see(14).lost, 3U);
  EXPECT_EQ(gaps.lost_total(), 5U);
  const auto restart = gaps.see(1);
  EXPECT_TRUE(restart.restarted);
  EXPECT_EQ(restart.lost, 0U);
  EXPECT_EQ(gaps.see(2).lost, 0U);
  EXPECT_EQ(gaps.lost_total(), 5U);
}

TEST(TauCellWatch, ScreenShowsStateDiagnosticsAndTheLastFiveEvents) {
  tau::cell::WatchView view;
  view.title = "robot 1, domain 0, prefix tau";
  EXPECT_NE(tau::cell::render_watch(view).find("state: none yet"), std::string::npos);
  view.state = sample_state();
  tau_msg_Diagnostics d{};
  d.latency_p50_ns = 12000;
  d.latency_p99_ns = 34500;
  d.latency_max_ns = 99000;
  d.compute_p99_ns = 8000;
  d.overruns = 3;
  d.bus_load_percent = 41.5;
  d.drives[1].node_id = 2;
  d.drives[1].emcy_count = 2;
  d.drives[1].emcy_history[0] = 0x8611;
  d.drives[1].emcy_history[1] = 0x2310;
  view.diagnostics = d;
  for (std::uint64_t n = 1; n <= 7; ++n) {
    tau_msg_Event e{};
    e.number = n;
    e.kind = tau_msg_EVENT_MODE;
    e.mode = tau_msg_MODE_HOLDING;
    view.add_event(e);
  }
  ASSERT_EQ(view.events.size(), 5U);
  EXPECT_EQ(view.events.front().number, 3U);
  const std::string screen = tau::cell::render_watch(view);
  EXPECT_NE(screen.find("robot 1, domain 0, prefix tau"), std::string::npos);
  EXPECT_NE(screen.find("mode jogging"), std::string::npos) << screen;
  EXPECT_NE(screen.find("p50     12.0  p99     34.5  max     99.0 us"), std::string::npos)
      << screen;
  EXPECT_NE(screen.find("overruns 3"), std::string::npos) << screen;
  EXPECT_NE(screen.find("bus load 41.5 %"), std::string::npos) << screen;
  EXPECT_NE(screen.find("EMCY 2: 0x8611 0x2310"), std::string::npos) << screen;
  EXPECT_EQ(screen.find("#2 mode "), std::string::npos) << screen;  // scrolled off
  EXPECT_NE(screen.find("#3 mode "), std::string::npos) << screen;
  EXPECT_NE(screen.find("#7 mode "), std::string::npos) << screen;
  EXPECT_EQ(screen.find('\x1b'), std::string::npos);  // the caller clears the screen
}

}  // namespace
