// DDS Security over Cyclone on loopback (unicast peers, CYCLONEDDS_URI set by ctest): the
// robot's RobotEndpoint runs here with the controller's identity; the other participant is a
// second process (dds_security_peer), since Cyclone matches endpoints of one process without
// the security plugins. Certificates are made per test with tools/dds-certs.
//
// Negative cases wait a bounded 3 s for what must not happen: discovery and the
// authentication handshake of an authorised peer take well under a second on loopback, and
// every negative case then runs an authorised peer against the same robot, which must get
// through, so "nothing arrived" does not come from a robot that was not reachable.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "peer_process.hpp"
#include "tau-cell/endpoint.hpp"
#include "tau/dds/dds.hpp"

#ifndef TAU_DDS_PEER
#error "TAU_DDS_PEER must name the dds_security_peer binary"
#endif
#ifndef TAU_DDS_CERTS
#error "TAU_DDS_CERTS must name tools/dds-certs"
#endif
#ifndef TAU_SECURE_XML
#error "TAU_SECURE_XML must name systemd/dds-security/cyclonedds-secure.xml"
#endif

namespace {

using tau::dds::BridgeConfig;
using tau::dds::RobotEndpoint;
using tau::test::PeerProcess;

constexpr int kNegativeWaitMs = 3000;   // bounded wait for what must not arrive
constexpr int kPositiveWaitMs = 15000;  // generous bound for what must arrive

std::string make_temp_dir() {
  const char* base = std::getenv("TMPDIR");
  std::string templ = std::string(base != nullptr ? base : "/tmp") + "/tau-dds-sec.XXXXXX";
  if (::mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  return templ;
}

// A cell's security files, made by tools/dds-certs into a fresh directory.
struct Cell {
  explicit Cell(const std::string& prefix, const std::string& options = "")
      : dir(make_temp_dir() + "/cell") {
    const std::string cmd = std::string(TAU_DDS_CERTS) + " --prefix " + prefix + " " + options +
                            " " + dir + " >/dev/null";
    if (std::system(cmd.c_str()) != 0) throw std::runtime_error("tools/dds-certs failed: " + cmd);
  }
  ~Cell() { std::filesystem::remove_all(std::filesystem::path(dir).parent_path()); }
  Cell(const Cell&) = delete;
  Cell& operator=(const Cell&) = delete;
  std::string dir;
};

std::string unique_prefix(const char* test) {
  return std::string("tausec_") + test + "_" + std::to_string(::getpid());
}

BridgeConfig secured(const std::string& prefix, const std::string& dir,
                     const std::string& identity) {
  BridgeConfig c;
  c.topic_prefix = prefix;
  c.security.enabled = true;
  c.security.dir = dir;
  c.security.identity = identity;
  return c;
}

// The robot side: publishes its state every 50 ms and answers every command "accepted",
// counting what it took.
class Robot {
 public:
  explicit Robot(const BridgeConfig& config) : sut_(config), thread_([this] { run(); }) {}
  ~Robot() {
    stop_ = true;
    thread_.join();
  }
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;

  std::vector<tau_msg_Command> commands() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return commands_;
  }

 private:
  void run() {
    std::uint64_t cycle = 0;
    auto next_state = std::chrono::steady_clock::now();
    tau_msg_Event started{};  // transient-local: a reader that comes later still gets it
    started.kind = tau_msg_EVENT_MODE;
    sut_.publish_event(started);
    while (!stop_) {
      if (std::chrono::steady_clock::now() >= next_state) {
        tau_msg_RobotState s{};
        s.cycle = ++cycle;
        s.mode = tau_msg_MODE_DISABLED;
        sut_.publish_state(s);
        sut_.publish_diagnostics(tau_msg_Diagnostics{});
        next_state += std::chrono::milliseconds(50);
      }
      sut_.wait(10);
      tau::dds::ReceivedCommand in;
      while (sut_.take_command(in)) {
        {
          const std::lock_guard<std::mutex> lock(mutex_);
          commands_.push_back(in.command);
        }
        (void)sut_.wait_reply_route(in.command.client_id, in.writer, 2000);
        (void)sut_.reply(in.command.client_id, in.command.seq, true, false, "");
      }
    }
  }

  RobotEndpoint sut_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<tau_msg_Command> commands_;
  std::thread thread_;  // last: starts once the rest is there
};

std::vector<std::string> peer_args(const std::string& prefix, const std::string& mode,
                                   int timeout_ms, const std::string& dir = "",
                                   const std::string& identity = "") {
  std::vector<std::string> a{"--prefix", prefix, "--timeout-ms", std::to_string(timeout_ms)};
  if (!dir.empty()) a.insert(a.end(), {"--security", dir, "--identity", identity});
  a.push_back(mode);
  return a;
}

// Runs an authorised cell against `robot` and checks that its ENABLE got through and was
// answered, and that it read a state.
void expect_authorised_cell_gets_through(Robot& robot, const std::string& prefix,
                                         const std::string& dir) {
  const std::size_t before = robot.commands().size();
  PeerProcess cell(TAU_DDS_PEER, peer_args(prefix, "command", kPositiveWaitMs, dir, "cell"));
  auto r = cell.results(3 * kPositiveWaitMs + 5000);
  EXPECT_EQ(r["error"], "");
  EXPECT_EQ(r["matched"], "1") << "the authorised cell did not discover the robot";
  EXPECT_EQ(r["reply"], "accepted");
  EXPECT_NE(r["state"], "none");
  EXPECT_EQ(cell.wait_exit(5000), 0);
  const auto commands = robot.commands();
  ASSERT_EQ(commands.size(), before + 1);
  EXPECT_EQ(commands.back().kind, tau_msg_COMMAND_ENABLE);
  EXPECT_EQ(std::to_string(commands.back().client_id), r["client"]);
}

TEST(DdsSecurity, AnAuthorisedCellCommandsTheRobotAndReadsItsState) {
  const std::string prefix = unique_prefix("authorised");
  const Cell cell(prefix);
  Robot robot(secured(prefix, cell.dir, "controller"));

  expect_authorised_cell_gets_through(robot, prefix, cell.dir);
}

TEST(DdsSecurity, AParticipantWithoutSecuritySeesNothingAndMovesNothing) {
  const std::string prefix = unique_prefix("insecure");
  const Cell cell(prefix);
  Robot robot(secured(prefix, cell.dir, "controller"));

  PeerProcess intruder(TAU_DDS_PEER, peer_args(prefix, "command", kNegativeWaitMs));
  auto r = intruder.results(4 * kNegativeWaitMs);

  EXPECT_EQ(r["error"], "");
  EXPECT_EQ(r["matched"], "0");
  EXPECT_EQ(r["reply"], "none");
  EXPECT_EQ(r["state"], "none");
  EXPECT_EQ(intruder.wait_exit(5000), 0);
  EXPECT_TRUE(robot.commands().empty()) << "an unauthenticated participant commanded the robot";
  expect_authorised_cell_gets_through(robot, prefix, cell.dir);
}

TEST(DdsSecurity, ACellWithACertificateOfAnotherCaSeesNothingAndMovesNothing) {
  const std::string prefix = unique_prefix("other_ca");
  const Cell cell(prefix);
  const Cell other(prefix);  // same prefix and roles, its own CA
  Robot robot(secured(prefix, cell.dir, "controller"));

  PeerProcess intruder(TAU_DDS_PEER,
                       peer_args(prefix, "command", kNegativeWaitMs, other.dir, "cell"));
  auto r = intruder.results(4 * kNegativeWaitMs);

  EXPECT_EQ(r["error"], "") << "the other CA's cell could not even make its participant";
  EXPECT_EQ(r["matched"], "0");
  EXPECT_EQ(r["reply"], "none");
  EXPECT_EQ(r["state"], "none");
  EXPECT_EQ(intruder.wait_exit(5000), 0);
  EXPECT_TRUE(robot.commands().empty()) << "a certificate of another CA commanded the robot";
  expect_authorised_cell_gets_through(robot, prefix, cell.dir);
}

TEST(DdsSecurity, AMonitorReadsStateEventsAndDiagnosticsButCannotCreateACommandWriter) {
  const std::string prefix = unique_prefix("monitor");
  const Cell cell(prefix);
  Robot robot(secured(prefix, cell.dir, "controller"));

  PeerProcess monitor(TAU_DDS_PEER,
                      peer_args(prefix, "monitor", kPositiveWaitMs, cell.dir, "monitor"));
  auto r = monitor.results(3 * kPositiveWaitMs);

  EXPECT_EQ(r["error"], "");
  EXPECT_EQ(r["state_reader"], "ok");
  EXPECT_NE(r["state"], "none") << "the monitor is authorised to read the state";
  EXPECT_EQ(r["command_writer"], "Not Allowed By Security");
  EXPECT_NE(r["cell_endpoint"].find("Not Allowed By Security"), std::string::npos)
      << r["cell_endpoint"];
  // What tau-cell state, wait, watch, record and events use: granted, and sends nothing.
  EXPECT_EQ(r["monitor_endpoint"], "ok");
  EXPECT_NE(r["monitor_state"], "none");
  EXPECT_EQ(r["monitor_event"], std::to_string(tau_msg_EVENT_MODE));
  EXPECT_EQ(r["monitor_diagnostics"], "ok");
  EXPECT_EQ(r["monitor_send"], "a monitor sends nothing (command)");
  EXPECT_EQ(monitor.wait_exit(5000), 0);
  EXPECT_TRUE(robot.commands().empty());
}

TEST(DdsSecurity, TheSecureCycloneConfigurationAloneMakesAMonitor) {
  // systemd/dds-security/cyclonedds-secure.xml with the test's files and loopback: the peer
  // gets no security settings of its own, only CYCLONEDDS_URI.
  const std::string prefix = unique_prefix("xml");
  const Cell cell(prefix);
  Robot robot(secured(prefix, cell.dir, "controller"));
  std::ifstream in(TAU_SECURE_XML);
  ASSERT_TRUE(in.good()) << TAU_SECURE_XML;
  std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto replace = [&xml](const std::string& from, const std::string& to) {
    const auto at = xml.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    xml.replace(at, from.size(), to);
  };
  for (int i = 0; i < 6; ++i) replace("/etc/tau/dds-security", cell.dir);
  replace("<NetworkInterface autodetermine=\"true\"/>", "<NetworkInterface name=\"lo\"/>");
  replace("</General>",
          "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto"
          "</ParticipantIndex><MaxAutoParticipantIndex>60</MaxAutoParticipantIndex><Peers>"
          "<Peer address=\"127.0.0.1\"/></Peers></Discovery>");
  const std::string config = cell.dir + "/cyclonedds-secure.xml";
  std::ofstream(config) << xml;

  PeerProcess monitor(TAU_DDS_PEER, peer_args(prefix, "monitor", kPositiveWaitMs),
                      {"CYCLONEDDS_URI=file://" + config});
  auto r = monitor.results(3 * kPositiveWaitMs);

  EXPECT_EQ(r["error"], "");
  EXPECT_NE(r["state"], "none") << "the configured monitor did not read the state";
  EXPECT_EQ(r["command_writer"], "Not Allowed By Security");
  EXPECT_EQ(monitor.wait_exit(5000), 0);
  EXPECT_TRUE(robot.commands().empty());
}

TEST(DdsSecurity, ASecuredEndpointWithoutItsFilesRefusesToStart) {
  const std::string prefix = unique_prefix("missing");
  const std::string empty = make_temp_dir();
  try {
    RobotEndpoint sut(secured(prefix, empty, "controller"));
    ADD_FAILURE() << "a secured endpoint started without certificates";
  } catch (const tau::dds::DdsError& e) {
    EXPECT_NE(std::string(e.what()).find(empty + "/ca.pem is missing"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("tools/dds-certs"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(empty);
}

TEST(DdsSecurity, ASecuredEndpointWhosePermissionsComeFromAnotherCaRefusesToStart) {
  const std::string prefix = unique_prefix("mixed");
  const Cell cell(prefix);
  const Cell other(prefix);
  std::filesystem::copy_file(other.dir + "/controller.permissions.p7s",
                             cell.dir + "/controller.permissions.p7s",
                             std::filesystem::copy_options::overwrite_existing);
  try {
    RobotEndpoint sut(secured(prefix, cell.dir, "controller"));
    ADD_FAILURE() << "a participant with permissions signed by another CA was created";
  } catch (const tau::dds::DdsError& e) {
    // Refused by the check before the participant, naming the file (security_check_test).
    EXPECT_NE(std::string(e.what()).find(cell.dir + "/controller.permissions.p7s: its signature "
                                         "does not verify"),
              std::string::npos)
        << e.what();
  }
}

// tools/dds-certs --cell-client-id: the cell may read the replies of its own client id only;
// a reply reader in another client's partition is refused by the access control.
TEST(DdsSecurity, ACellRestrictedToItsClientIdCannotReadAnotherClientsReplies) {
  const std::string prefix = unique_prefix("clientid");
  const Cell cell(prefix, "--cell-client-id 77");
  BridgeConfig own = secured(prefix, cell.dir, "cell");
  own.client_id = 77;
  EXPECT_NO_THROW(tau::cell::CellEndpoint sut(own));
  BridgeConfig other = own;
  other.client_id = 78;
  try {
    tau::cell::CellEndpoint sut(other);
    ADD_FAILURE() << "a reply reader in another client's partition was created";
  } catch (const tau::dds::DdsError& e) {
    EXPECT_NE(std::string(e.what()).find("command_reply"), std::string::npos) << e.what();
  }
}

TEST(DdsSecurity, ABadIdentityIsRefusedByTheConfigurationCheck) {
  BridgeConfig c = secured("tau", "/etc/tau/dds-security", "../ca");
  EXPECT_THROW(tau::dds::validate(c), tau::dds::DdsError);
  c.security.enabled = false;
  EXPECT_NO_THROW(tau::dds::validate(c));  // unused while security is off
}

}  // namespace
