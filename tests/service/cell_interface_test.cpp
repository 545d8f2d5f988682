// The cell interface as an integrator's client sees it: the real Middleware and Controller (its
// loop stepped by a thread at 1 kHz over ideal in-process drives) behind real Cyclone DDS on
// loopback, and CellEndpoint clients. The CAN side is covered over vcan in tests/e2e.
#include <dds/dds.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "support/ideal_drives.hpp"
#include "tau-cell/endpoint.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/service/flight_dump.hpp"
#include "tau/service/middleware.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using tau::loop::Vec3;

// Three ideal drives: enabled three cycles after being asked, actual = the last setpoint.
using IdealBus = tau::test::IdealDrives;  // tests/support/ideal_drives.hpp

// One robot: controller + loop thread + middleware thread, on its own robot id; with
// `recorder_dir`, a flight recorder of 2 s writing there.
class Robot {
 public:
  Robot(const tau::dds::BridgeConfig& dds, int link_timeout_ms, const char* recorder_dir = nullptr)
      : bus_(tau::kin::nominal_ik(tau::kin::reference_geometry(), Vec3(1.35, 0, 0)).theta_rad),
        controller_(tau::kin::reference_geometry(), nullptr, controller_config()),
        config_(with_timeout(dds, link_timeout_ms)),
        endpoint_(config_),
        middleware_(endpoint_, controller_, config_, 1'000'000) {
    if (recorder_dir != nullptr) {
      recorder_ = std::make_unique<tau::service::FlightRecorder>(2000, 100);
      dumper_ = std::make_unique<tau::service::FlightDumper>(
          *recorder_, tau::service::FlightDumper::Config{recorder_dir, 20});
      middleware_.attach_recorder(*recorder_, *dumper_);
    }
    loop_ = std::thread([this] {
      tau::canopen::DriveStates drives;  // no master here: the ideal drives' view is empty
      drives.count = 3;
      tau::loop::CycleStats timing;
      tau::loop::Mode previous = controller_.mode();
      auto next = Clock::now();
      while (!stop_.load()) {
        next += std::chrono::milliseconds(1);
        std::this_thread::sleep_until(next);
        const auto now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             Clock::now().time_since_epoch()).count();
        controller_.step(now, bus_);
        if (recorder_) {
          ++timing.cycles;
          recorder_->record(tau::service::make_flight_record(now, timing, controller_, drives));
          if (controller_.mode() == tau::loop::Mode::kFault &&
              previous != tau::loop::Mode::kFault) {
            recorder_->on_fault(controller_.fault_code());
          }
        }
        previous = controller_.mode();
        mode_.store(static_cast<int>(controller_.mode()));
      }
    });
    middleware_thread_ = std::thread([this] {
      while (!stop_.load()) middleware_.poll(10, true, {});
    });
  }
  ~Robot() {
    stop_.store(true);
    loop_.join();
    middleware_thread_.join();
  }
  [[nodiscard]] tau::loop::Mode mode() const { return static_cast<tau::loop::Mode>(mode_.load()); }
  /// Sets a drive fault (the ideal drives report it until a fault reset).
  void fault() { bus_.fault.store(true, std::memory_order_relaxed); }

 private:
  static tau::loop::ControllerConfig controller_config() {
    tau::loop::ControllerConfig c;
    c.snapshot_every = 20;  // 50 Hz state
    // The stream test's sender is a test thread on a loaded CI machine (a VM may run beside
    // it): a 250 ms playback delay rides out its stalls, where the default 20 ms ended the
    // stream early in one CI run. The point of that test is the path and the stop on silence.
    c.stream_delay_s = 0.25;
    // A test thread on a shared CI machine, not a real-time loop: late cycles are not its
    // subject ([stops] overrun_burst is tested in tests/loop).
    c.overrun_burst = 0;
    return c;
  }
  static tau::dds::BridgeConfig with_timeout(tau::dds::BridgeConfig c, int ms) {
    c.link_timeout_ms = ms;
    return c;
  }
  IdealBus bus_;
  tau::loop::Controller controller_;
  tau::dds::BridgeConfig config_;
  tau::dds::RobotEndpoint endpoint_;
  tau::service::Middleware middleware_;
  std::unique_ptr<tau::service::FlightRecorder> recorder_;
  std::unique_ptr<tau::service::FlightDumper> dumper_;
  std::atomic<bool> stop_{false};
  std::atomic<int> mode_{0};
  std::thread loop_;
  std::thread middleware_thread_;
};

tau::dds::BridgeConfig unique_config(const char* test, std::uint32_t robot_id = 1) {
  tau::dds::BridgeConfig c;
  c.robot_id = robot_id;
  c.topic_prefix = std::string("taucell_") + test + "_" + std::to_string(::getpid());
  return c;
}

tau_msg_Command make(std::int32_t kind, double x = 0, double y = 0, double z = 0,
                     double speed = 0) {
  tau_msg_Command c{};
  c.kind = kind;
  c.target[0] = x;
  c.target[1] = y;
  c.target[2] = z;
  c.max_speed = speed;
  return c;
}

tau_msg_CommandReply ask(tau::cell::CellEndpoint& cell, const tau_msg_Command& c) {
  const auto seq = cell.send(c);
  const auto r = cell.wait_reply(seq, 10000);
  EXPECT_TRUE(r.has_value()) << "no reply to seq " << seq;
  return r.value_or(tau_msg_CommandReply{});
}

// Waits for a state in `mode`, heartbeating meanwhile.
std::optional<tau_msg_RobotState> wait_mode(tau::cell::CellEndpoint& cell, std::int32_t mode,
                                            int timeout_ms, bool heartbeat = true) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (Clock::now() < deadline) {
    if (heartbeat) cell.heartbeat();
    const auto s = cell.next_state(50);
    if (s && s->mode == mode) return s;
  }
  return std::nullopt;
}

class CellInterface : public ::testing::Test {
 protected:
  void start(const char* name, int link_timeout_ms = 1000, const char* recorder_dir = nullptr) {
    config_ = unique_config(name);
    robot_ = std::make_unique<Robot>(config_, link_timeout_ms, recorder_dir);
    cell_ = std::make_unique<tau::cell::CellEndpoint>(config_);
    ASSERT_TRUE(cell_->wait_for_robot(10000));
  }
  void enable() {
    ASSERT_TRUE(ask(*cell_, make(tau_msg_COMMAND_ENABLE)).accepted);
    ASSERT_TRUE(wait_mode(*cell_, tau_msg_MODE_HOLDING, 10000).has_value());
  }
  tau::dds::BridgeConfig config_;
  std::unique_ptr<Robot> robot_;
  std::unique_ptr<tau::cell::CellEndpoint> cell_;
};

// Issue 11, defect 2: 1000 commands back to back, every one answered exactly once (accepted,
// or rejected as busy), none lost.
TEST_F(CellInterface, ThousandBackToBackCommandsAreEachAnsweredOnce) {
  start("flood");
  constexpr int kCommands = 1000;
  std::set<std::uint64_t> sent;
  for (int i = 0; i < kCommands; ++i) sent.insert(cell_->send(make(tau_msg_COMMAND_STOP)));
  std::set<std::uint64_t> answered;
  int accepted = 0;
  int busy = 0;
  int other = 0;
  while (answered.size() < sent.size()) {
    const auto r = cell_->next_reply(10000);
    if (!r) break;
    EXPECT_TRUE(answered.insert(r->seq).second) << "a second reply to " << r->seq;
    if (r->accepted) {
      ++accepted;
    } else if (r->busy) {
      ++busy;
    } else {
      ++other;
      ADD_FAILURE() << r->reason;
    }
  }
  EXPECT_EQ(answered, sent);
  EXPECT_EQ(other, 0);
  EXPECT_FALSE(cell_->next_reply(300).has_value()) << "more replies than commands";
  std::printf("1000 commands: %d accepted, %d busy\n", accepted, busy);
}

// Issue 28 item 3: DUMP asks the flight recorder for a file; the reply comes at once, the
// EVENT_RECORDING with the command's client and seq names the file; a fault makes one too.
TEST_F(CellInterface, DumpWritesARecordingThatTheEventNames) {
  std::string dir = (std::filesystem::temp_directory_path() / "tau-dump-XXXXXX").string();
  ASSERT_NE(::mkdtemp(dir.data()), nullptr);
  start("dump", 1000, dir.c_str());
  enable();
  // Some cycles in holding first (a condition on the loop's cycle count, not a sleep).
  const auto held = wait_mode(*cell_, tau_msg_MODE_HOLDING, 10000);
  ASSERT_TRUE(held.has_value());
  const auto later = [&] {
    for (int i = 0; i < 200; ++i) {
      const auto st = cell_->next_state(100);
      if (st && st->mode == tau_msg_MODE_HOLDING && st->cycle >= held->cycle + 100) return true;
    }
    return false;
  };
  ASSERT_TRUE(later()) << "the loop did not go on holding";
  const auto wait_recording = [&](std::uint32_t client, std::uint64_t seq) {
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < deadline) {
      const auto e = cell_->next_event(100);
      if (e && e->kind == tau_msg_EVENT_RECORDING && e->client_id == client && e->seq == seq) {
        return std::optional<tau_msg_Event>(e);
      }
    }
    return std::optional<tau_msg_Event>();
  };
  const auto seq = cell_->send(make(tau_msg_COMMAND_DUMP));
  const auto reply = cell_->wait_reply(seq, 10000);
  ASSERT_TRUE(reply.has_value());
  EXPECT_TRUE(reply->accepted) << reply->reason;
  const auto asked = wait_recording(cell_->client_id(), seq);
  ASSERT_TRUE(asked.has_value()) << "no EVENT_RECORDING for the DUMP";
  const std::string path = asked->text;
  EXPECT_EQ(path.rfind(dir + "/flight-", 0), 0U) << path;
  std::ifstream in(path);
  std::string first;
  std::getline(in, first);
  EXPECT_EQ(first, tau::service::kFlightFormat) << path;
  std::size_t holding_rows = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.find(",holding,") != std::string::npos) ++holding_rows;
  }
  EXPECT_GE(holding_rows, 100U) << "the cycles before the DUMP are not in " << path;

  robot_->fault();
  ASSERT_TRUE(wait_mode(*cell_, tau_msg_MODE_FAULT, 10000).has_value());
  const auto faulted = wait_recording(0, 0);
  ASSERT_TRUE(faulted.has_value()) << "no EVENT_RECORDING for the fault";
  EXPECT_NE(faulted->code, 0U);
  EXPECT_NE(std::string(faulted->text).find("-fault-"), std::string::npos) << faulted->text;
  std::filesystem::remove_all(dir);
}

TEST_F(CellInterface, DumpWithoutARecorderIsRefused) {
  start("nodump");
  const auto r = ask(*cell_, make(tau_msg_COMMAND_DUMP));
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "no flight recorder ([recorder] seconds = 0)");
}

TEST_F(CellInterface, BadCommandsAreRejectedWithAReason) {
  start("bad");
  auto r = ask(*cell_, make(99));
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "unknown command kind 99");
  // A repeated and a stale seq (defect 6).
  tau_msg_Command c = make(tau_msg_COMMAND_STOP);
  const auto seq = cell_->send(c);
  ASSERT_TRUE(cell_->wait_reply(seq, 5000).has_value());
  c.seq = seq;
  cell_->send(c, /*keep_seq=*/true);
  r = cell_->wait_reply(seq, 5000).value_or(tau_msg_CommandReply{});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(std::string(r.reason).find("repeats or precedes"), std::string::npos) << r.reason;
  c.seq = seq - 1000;
  cell_->send(c, true);
  r = cell_->wait_reply(seq - 1000, 5000).value_or(tau_msg_CommandReply{});
  EXPECT_FALSE(r.accepted);
  // Another protocol version, from a writer of its own (CellEndpoint always sends its own
  // version); the reply is addressed to the client id it names.
  tau::dds::Participant raw(config_);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  const dds_entity_t writer = dds_create_writer(raw.handle(), raw.command_topic(), q, nullptr);
  dds_delete_qos(q);
  ASSERT_GT(writer, 0);
  tau_msg_Command old = make(tau_msg_COMMAND_ENABLE);
  old.robot_id = config_.robot_id;
  old.client_id = cell_->client_id();
  old.protocol_version = 1;
  old.seq = seq + 5;
  dds_publication_matched_status_t st{};
  for (int i = 0; i < 500 && st.current_count == 0; ++i) {
    dds_get_publication_matched_status(writer, &st);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(dds_write(writer, &old), DDS_RETCODE_OK);
  r = cell_->wait_reply(old.seq, 5000).value_or(tau_msg_CommandReply{});
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(std::string(r.reason).find("protocol version 1"), std::string::npos) << r.reason;
  // Rejections are events too.
  bool saw = false;
  while (auto e = cell_->next_event(500)) {
    saw = saw || (e->kind == tau_msg_EVENT_REJECTED && e->client_id == cell_->client_id());
  }
  EXPECT_TRUE(saw);
}

// A cell that goes quiet while the robot moves on its command: stopped within the timeout.
TEST_F(CellInterface, ALinkThatGoesQuietMidMoveStopsTheRobotWithinTheTimeout) {
  start("link", 300);
  enable();
  ASSERT_TRUE(ask(*cell_, make(tau_msg_COMMAND_MOVE_TO, 1.35, 0.3, 0.0, 0.05)).accepted);
  ASSERT_TRUE(wait_mode(*cell_, tau_msg_MODE_MOVING, 5000).has_value());
  const auto quiet = Clock::now();
  // The stop is seen in its event: STOPPING lasts about 70 ms here, and the middleware
  // publishes only the newest snapshot, so a state sample in STOPPING can be skipped when that
  // thread is held up (it was, under ThreadSanitizer on a loaded machine); events are not.
  bool link_lost = false;
  const auto event_deadline = quiet + std::chrono::milliseconds(5000);
  while (!link_lost && Clock::now() < event_deadline) {
    const auto e = cell_->next_event(50);
    link_lost = e && e->kind == tau_msg_EVENT_LINK_LOST;
  }
  const auto detected = Clock::now();
  ASSERT_TRUE(link_lost);
  ASSERT_TRUE(wait_mode(*cell_, tau_msg_MODE_HOLDING, 5000, false).has_value());
  const double ms = std::chrono::duration<double, std::milli>(detected - quiet).count();
  EXPECT_GE(ms, 250.0);
  EXPECT_LT(ms, 3000.0);
  std::printf("link timeout 300 ms: stop seen by the cell %.0f ms after it went quiet\n", ms);
  // While the cell heartbeats, a long move is not stopped.
  ASSERT_TRUE(ask(*cell_, make(tau_msg_COMMAND_MOVE_TO, 1.35, 0.0, 0.0, 0.05)).accepted);
  const auto moving_until = Clock::now() + std::chrono::milliseconds(1500);
  while (Clock::now() < moving_until) {
    cell_->heartbeat();
    const auto s = cell_->next_state(50);
    if (s) {
      ASSERT_NE(s->mode, tau_msg_MODE_STOPPING) << "stopped although the cell heartbeats";
    }
  }
}

// The state says, per client, the last command the loop had taken by the sample's cycle
// (ClientStats.last_seq): after an accepted move, every sample that names it shows the move
// under way or done, none the robot still holding where it was; another client's commands
// (a later start: larger seqs) do not count for this one. tau-cell's waits rely on it.
TEST_F(CellInterface, EachClientsLastSeqInTheStateIsWhatTheLoopHadTaken) {
  start("taken");
  enable();
  tau::cell::CellEndpoint other(config_);
  ASSERT_TRUE(other.wait_for_robot(10000));
  ASSERT_NE(other.client_id(), cell_->client_id());
  const std::uint64_t other_seq = other.send(make(tau_msg_COMMAND_STOP));  // at rest: harmless
  ASSERT_TRUE(other.wait_reply(other_seq, 10000).value_or(tau_msg_CommandReply{}).accepted);
  const auto listed = [](const tau_msg_RobotState& st, std::uint32_t id) -> const tau_msg_ClientStats* {
    for (std::size_t i = 0; i < std::min<std::size_t>(st.client_count, 8); ++i) {
      if (st.clients[i].client_id == id) return &st.clients[i];
    }
    return nullptr;
  };
  for (int round = 0; round < 4; ++round) {
    const double y = round % 2 == 0 ? 0.1 : -0.1;
    const std::uint64_t seq = cell_->send(make(tau_msg_COMMAND_MOVE_TO, 1.3, y, 0.0, 0.5));
    bool named = false;
    bool done = false;
    const auto deadline = Clock::now() + std::chrono::seconds(20);
    while (!done && Clock::now() < deadline) {
      cell_->heartbeat();
      const auto st = cell_->next_state(50);
      if (!st) continue;
      const tau_msg_ClientStats* me = listed(*st, cell_->client_id());
      ASSERT_NE(me, nullptr);
      const tau_msg_ClientStats* them = listed(*st, other.client_id());
      ASSERT_NE(them, nullptr);
      EXPECT_EQ(them->last_seq, other_seq);
      if (me->last_seq < seq) {
        ASSERT_FALSE(named) << "last_seq went back";
        continue;
      }
      EXPECT_EQ(me->last_seq, seq);
      if (!named) {
        named = true;
        EXPECT_TRUE(st->mode == tau_msg_MODE_MOVING || st->active_seq == seq)
            << "the first sample naming move " << seq << " is in mode " << st->mode
            << " with move " << st->active_seq;
      }
      done = st->mode == tau_msg_MODE_HOLDING && std::abs(st->tcp_command_m[1] - y) < 1e-6;
    }
    EXPECT_TRUE(done) << "move " << seq << " not done within 20 s";
  }
}

TEST_F(CellInterface, TwoRobotsInOneDomainAnswerOnlyTheirOwnCommands) {
  config_ = unique_config("two", 1);
  tau::dds::BridgeConfig second = config_;
  second.robot_id = 2;
  Robot robot1(config_, 1000);
  Robot robot2(second, 1000);
  tau::cell::CellEndpoint cell1(config_);
  tau::cell::CellEndpoint cell2(second);
  ASSERT_TRUE(cell1.wait_for_robot(10000));
  ASSERT_TRUE(cell2.wait_for_robot(10000));
  ASSERT_TRUE(ask(cell1, make(tau_msg_COMMAND_ENABLE)).accepted);
  ASSERT_TRUE(wait_mode(cell1, tau_msg_MODE_HOLDING, 10000).has_value());
  // Robot 2 was not enabled by robot 1's command.
  const auto s2 = cell2.next_state(2000);
  ASSERT_TRUE(s2.has_value());
  EXPECT_EQ(s2->robot_id, 2U);
  EXPECT_EQ(s2->mode, tau_msg_MODE_DISABLED);
  EXPECT_EQ(robot2.mode(), tau::loop::Mode::kDisabled);
  EXPECT_EQ(robot1.mode(), tau::loop::Mode::kHolding);
  const auto r = ask(cell2, make(tau_msg_COMMAND_MOVE_TO, 1.3, 0.0, 0.0));
  EXPECT_FALSE(r.accepted);  // robot 2 is not enabled
  EXPECT_STREQ(r.reason, "robot is not enabled: send ENABLE and wait for holding");
}

// A circle streamed over DDS at 100 Hz is followed; a stream that stops (no STREAM_STOP, the
// cell just goes silent) ends in a controlled stop.
TEST_F(CellInterface, AStreamedCircleIsFollowedAndADroppedStreamStops) {
  start("stream");
  enable();
  const auto held = cell_->next_state(2000);
  ASSERT_TRUE(held.has_value());
  const Vec3 p0(held->tcp_command_m[0], held->tcp_command_m[1], held->tcp_command_m[2]);
  const Vec3 c0 = p0 - Vec3(0.05, 0.0, 0.0);
  ASSERT_TRUE(ask(*cell_, make(tau_msg_COMMAND_STREAM_START)).accepted);
  const auto t0 = Clock::now();
  double worst = 0.0;
  int states = 0;
  bool streaming = false;  // a state sampled before the STREAM_START was taken may come first
  for (int k = 0; k <= 200; ++k) {  // 2 s at 100 Hz, 0.5 rad/s^2 up to 1 rad/s (5 cm/s)
    const double t = 0.01 * k;
    const double phase = t < 2.0 ? 0.25 * t * t : 0.0;
    const double p[3] = {c0.x() + 0.05 * std::cos(phase), c0.y() + 0.05 * std::sin(phase), p0.z()};
    std::this_thread::sleep_until(t0 + std::chrono::microseconds(static_cast<long>(t * 1e6)));
    cell_->send_setpoint(t, p);
    while (auto s = cell_->next_state(0)) {
      if (!streaming && s->mode == tau_msg_MODE_HOLDING) continue;
      streaming = true;
      ASSERT_EQ(s->mode, tau_msg_MODE_STREAMING) << "the stream ended early";
      const double r = std::hypot(s->tcp_command_m[0] - c0.x(), s->tcp_command_m[1] - c0.y());
      worst = std::max(worst, std::abs(r - 0.05));
      ++states;
    }
  }
  EXPECT_GT(states, 20);
  EXPECT_LT(worst, 5e-6) << "the commanded TCP left the streamed circle";
  // Silence: the robot brakes to holding and says why.
  ASSERT_TRUE(wait_mode(*cell_, tau_msg_MODE_HOLDING, 5000, false).has_value());
  bool ended = false;
  while (auto e = cell_->next_event(300)) ended = ended || e->kind == tau_msg_EVENT_STREAM_ENDED;
  EXPECT_TRUE(ended);
}

// Command -> reply over loopback, median and p99 (printed; a test asserts no timing).
TEST_F(CellInterface, CommandToReplyLatency) {
  start("latency");
  std::vector<double> us;
  for (int i = 0; i < 500; ++i) {
    const auto t0 = Clock::now();
    const auto r = ask(*cell_, make(tau_msg_COMMAND_STOP));
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    ASSERT_TRUE(r.accepted);
  }
  std::sort(us.begin(), us.end());
  std::printf("command -> reply (in-process loop at 1 kHz, DDS loopback): median %.0f us, "
              "p99 %.0f us, max %.0f us (500 commands)\n",
              us[us.size() / 2], us[us.size() * 99 / 100], us.back());
  EXPECT_EQ(us.size(), 500U);
}

}  // namespace
