// The cell interface under load (issue 25): the real Middleware and Controller (its loop stepped
// at 1 kHz over ideal in-process drives) behind real Cyclone DDS on loopback, in this process
// or in a child process (then replies and events cross loopback UDP and do wait for
// acknowledgements, the middleware's back-pressure path). Four clients send
// 1000 mixed commands each (queued MOVE_TO, SET_OVERRIDE, an unknown kind) while a fifth floods
// bad ones; a monitor takes the events as they come. Invariants: exactly one reply per command,
// to its client only; no gap in the event numbers at the monitor; every accepted move ends in
// MOVE_DONE or MOVE_CANCELLED; a participant that joins after a fault and 1000 rejections gets
// the current fault at once. Every wait is on a condition, with a generous deadline (a loaded
// 2-core machine).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <dds/dds.h>

#include "support/ideal_drives.hpp"
#include "tau-cell/endpoint.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/service/middleware.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using tau::loop::Vec3;

constexpr std::uint32_t kInjectedFault = (2U << 24) | (1U << 16) | 0x8611U;  // node 2, EMCY

// Three ideal drives (enabled three cycles after being asked, actual = the last setpoint) that
// report a drive fault of node 2 while `fault` is set.
using IdealBus = tau::test::IdealDrives;  // tests/support/ideal_drives.hpp

// One robot: controller + loop thread + middleware thread.
class Robot {
 public:
  explicit Robot(const tau::dds::BridgeConfig& dds)
      : bus(tau::kin::nominal_ik(tau::kin::reference_geometry(), Vec3(1.35, 0, 0)).theta_rad),
        controller_(tau::kin::reference_geometry(), nullptr, controller_config()),
        endpoint_(dds),
        middleware_(endpoint_, controller_, dds, 1'000'000) {
    bus.fault_code = kInjectedFault;  // reported while set: no fault reset clears it
    bus.fault_text = "EMCY 0x8611 following error";
    bus.clear_on_reset = false;
    loop_ = std::thread([this] {
      auto next = Clock::now();
      while (!stop_.load()) {
        next += std::chrono::milliseconds(1);
        std::this_thread::sleep_until(next);
        if (Clock::now() > next + std::chrono::milliseconds(50)) next = Clock::now();  // re-phase
        const auto now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             Clock::now().time_since_epoch()).count();
        controller_.step(now, bus);
      }
    });
    middleware_thread_ = std::thread([this] {
      while (!stop_.load()) middleware_.poll(10, true, {});
    });
  }
  ~Robot() { stop(); }
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;
  void stop() {
    stop_.store(true);
    if (loop_.joinable()) loop_.join();
    if (middleware_thread_.joinable()) middleware_thread_.join();
  }
  /// The middleware's counters: after stop() only (the middleware thread writes them).
  [[nodiscard]] const tau::service::MiddlewareCounters& counters() const {
    return middleware_.counters();
  }

  IdealBus bus;

 private:
  static tau::loop::ControllerConfig controller_config() {
    tau::loop::ControllerConfig c;
    c.snapshot_every = 20;  // 50 Hz state
    // A test thread on a shared CI machine, not a real-time loop: late cycles are not its
    // subject ([stops] overrun_burst is tested in tests/loop).
    c.overrun_burst = 0;
    return c;
  }
  tau::loop::Controller controller_;
  tau::dds::RobotEndpoint endpoint_;
  tau::service::Middleware middleware_;
  std::atomic<bool> stop_{false};
  std::thread loop_;
  std::thread middleware_thread_;
};

// The robot of the load test, in this process or in a child process (then its replies and
// events cross loopback UDP, where a reader's acknowledgements can fall behind).
class RobotHandle {
 public:
  virtual ~RobotHandle() = default;
  virtual void inject_fault() = 0;
  /// Stops the robot; its middleware's counters then.
  virtual tau::service::MiddlewareCounters stop() = 0;
};

class InProcessRobot : public RobotHandle {
 public:
  explicit InProcessRobot(const tau::dds::BridgeConfig& config) : robot_(config) {}
  void inject_fault() override { robot_.bus.fault.store(true); }
  tau::service::MiddlewareCounters stop() override {
    robot_.stop();
    return robot_.counters();
  }

 private:
  Robot robot_;
};

// Forked before this process has any DDS entity (its test runs first); commands over a pipe:
// 'f' injects the fault, 'q' stops it and has its counters written back.
class ForkedRobot : public RobotHandle {
 public:
  explicit ForkedRobot(const tau::dds::BridgeConfig& config) {
    int to_child[2];
    int from_child[2];
    if (::pipe(to_child) != 0 || ::pipe(from_child) != 0) return;
    pid_ = ::fork();
    if (pid_ == 0) {
      ::close(to_child[1]);
      ::close(from_child[0]);
      tau::service::MiddlewareCounters counters{};
      {
        Robot robot(config);
        char c = 0;
        while (::read(to_child[0], &c, 1) == 1 && c != 'q') {
          if (c == 'f') robot.bus.fault.store(true);
        }
        robot.stop();
        counters = robot.counters();
      }
      (void)!::write(from_child[1], &counters, sizeof counters);
      ::_exit(0);
    }
    ::close(to_child[0]);
    ::close(from_child[1]);
    to_child_ = to_child[1];
    from_child_ = from_child[0];
  }
  ~ForkedRobot() override {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    if (to_child_ >= 0) ::close(to_child_);
    if (from_child_ >= 0) ::close(from_child_);
  }
  ForkedRobot(const ForkedRobot&) = delete;
  ForkedRobot& operator=(const ForkedRobot&) = delete;
  [[nodiscard]] bool started() const { return pid_ > 0; }
  void inject_fault() override { (void)!::write(to_child_, "f", 1); }
  tau::service::MiddlewareCounters stop() override {
    tau::service::MiddlewareCounters counters{};
    (void)!::write(to_child_, "q", 1);
    if (::read(from_child_, &counters, sizeof counters) != sizeof counters) {
      ADD_FAILURE() << "the robot process ended without its counters";
    }
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
    return counters;
  }

 private:
  pid_t pid_ = -1;
  int to_child_ = -1;
  int from_child_ = -1;
};

tau::dds::BridgeConfig unique_config(const char* test) {
  tau::dds::BridgeConfig c;
  c.robot_id = 7;
  c.link_timeout_ms = 0;  // the clients' pauses under load are not the subject here
  c.topic_prefix = std::string("tauload_") + test + "_" + std::to_string(::getpid());
  return c;
}

tau_msg_Command make(std::int32_t kind) {
  tau_msg_Command c{};
  c.kind = kind;
  return c;
}

// Sends with the caller's seq; a write that timed out (the robot's reader full: flow control)
// was not made and is made again.
void send(tau::cell::CellEndpoint& cell, tau_msg_Command c) {
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  for (;;) {
    try {
      (void)cell.send(c, /*keep_seq=*/true);
      return;
    } catch (const tau::dds::DdsError&) {
      if (Clock::now() > deadline) throw;
    }
  }
}

// One client's replies, taken by a thread of its own while it sends.
class ReplyCollector {
 public:
  explicit ReplyCollector(tau::cell::CellEndpoint& cell) : cell_(cell) {
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        const auto r = cell_.next_reply(50);
        if (!r) continue;
        const std::lock_guard<std::mutex> lock(mutex_);
        replies_.push_back(*r);
      }
    });
  }
  ~ReplyCollector() { stop(); }
  ReplyCollector(const ReplyCollector&) = delete;
  ReplyCollector& operator=(const ReplyCollector&) = delete;
  void stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }
  [[nodiscard]] std::size_t count() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return replies_.size();
  }
  // Waits until `n` replies are there; false at the deadline.
  bool wait_for(std::size_t n, std::chrono::seconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (count() < n) {
      if (Clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return true;
  }
  [[nodiscard]] std::vector<tau_msg_CommandReply> replies() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return replies_;
  }

 private:
  tau::cell::CellEndpoint& cell_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<tau_msg_CommandReply> replies_;
  std::thread thread_;
};

// A monitor that takes every event as it comes (a reader that keeps up).
class EventCollector {
 public:
  explicit EventCollector(const tau::dds::BridgeConfig& config)
      : cell_(config, tau::dds::Role::kMonitor) {
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        const auto e = cell_.next_event(50);
        if (!e) continue;
        const std::lock_guard<std::mutex> lock(mutex_);
        events_.push_back(*e);
      }
    });
  }
  ~EventCollector() {
    stop_.store(true);
    thread_.join();
  }
  EventCollector(const EventCollector&) = delete;
  EventCollector& operator=(const EventCollector&) = delete;
  [[nodiscard]] std::vector<tau_msg_Event> events() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return events_;
  }
  tau::cell::CellEndpoint& cell() { return cell_; }

 private:
  tau::cell::CellEndpoint cell_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::vector<tau_msg_Event> events_;
  std::thread thread_;
};

// Every reply sample written in one client's partition, read without any filter: what that
// client's participant receives on the wire.
class PartitionTap {
 public:
  PartitionTap(const tau::dds::BridgeConfig& config, const std::string& partition)
      : participant_(config) {
    dds_qos_t* sq = dds_create_qos();
    const char* names[1] = {partition.c_str()};
    dds_qset_partition(sq, 1, names);
    const dds_entity_t sub = dds_create_subscriber(participant_.handle(), sq, nullptr);
    dds_delete_qos(sq);
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
    dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
    reader_ = dds_create_reader(sub, participant_.reply_topic(), q, nullptr);
    dds_delete_qos(q);
  }
  [[nodiscard]] bool ok() const { return reader_ > 0; }
  // Whether the robot's reply writer has matched this reader within `timeout`. The robot
  // creates a client's reply writer at its first command and waits only for that client's own
  // reader, so this volatile tap can miss that first reply (it did with the robot in another
  // process under TSan): the replies counted are those after the match.
  [[nodiscard]] bool wait_matched(std::chrono::seconds timeout) const {
    const auto deadline = Clock::now() + timeout;
    dds_subscription_matched_status_t m{};
    while (dds_get_subscription_matched_status(reader_, &m) == DDS_RETCODE_OK &&
           m.current_count == 0) {
      if (Clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return m.current_count > 0;
  }
  // Takes what arrived; returns the client ids seen (with counts), not counting replies to
  // `ignored_seq`.
  std::map<std::uint32_t, int> take_all(std::uint64_t ignored_seq = ~std::uint64_t{0}) {
    for (;;) {
      tau_msg_CommandReply r{};
      void* samples[1] = {&r};
      dds_sample_info_t info{};
      if (dds_take(reader_, samples, &info, 1, 1) != 1) break;
      if (info.valid_data && r.seq != ignored_seq) ++seen_[r.client_id];
    }
    return seen_;
  }

 private:
  tau::dds::Participant participant_;
  dds_entity_t reader_ = 0;
  std::map<std::uint32_t, int> seen_;
};

bool wait_status(tau::cell::CellEndpoint& cell, std::int32_t mode, tau_msg_Status& out,
                 std::chrono::seconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    const auto s = cell.next_status(100);
    if (s && s->mode == mode) {
      out = *s;
      return true;
    }
  }
  return false;
}

void mixed_load(const tau::dds::BridgeConfig& config, RobotHandle& robot) {
  EventCollector monitor(config);
  constexpr int kClients = 4;
  constexpr int kCommands = 1000;
  std::vector<std::unique_ptr<tau::cell::CellEndpoint>> cells;
  for (int i = 0; i < kClients + 1; ++i) {  // the last one floods
    cells.push_back(std::make_unique<tau::cell::CellEndpoint>(config));
    ASSERT_TRUE(cells.back()->wait_for_robot(20000));
  }
  ASSERT_TRUE(monitor.cell().wait_for_robot(20000));
  tau::cell::CellEndpoint& owner = *cells[0];
  PartitionTap tap(config, tau::dds::reply_partition(config.robot_id, owner.client_id()));
  ASSERT_TRUE(tap.ok());
  std::vector<std::unique_ptr<ReplyCollector>> collectors;
  for (auto& c : cells) collectors.push_back(std::make_unique<ReplyCollector>(*c));

  // The owner enables; its moves are the ones that run.
  const std::uint64_t enable_seq = owner.send(make(tau_msg_COMMAND_ENABLE));
  ASSERT_TRUE(collectors[0]->wait_for(1, std::chrono::seconds(30)));
  ASSERT_TRUE(tap.wait_matched(std::chrono::seconds(30)));  // the owner's writer exists now
  tau_msg_Status st{};
  ASSERT_TRUE(wait_status(monitor.cell(), tau_msg_MODE_HOLDING, st, std::chrono::seconds(30)));
  const auto home = monitor.cell().next_state(5000);
  ASSERT_TRUE(home.has_value());
  const double x0 = home->tcp_command_m[0];

  // Four clients x 1000 mixed commands, back to back; the fifth floods unknown kinds meanwhile.
  std::vector<std::set<std::uint64_t>> sent(kClients + 1);
  std::vector<std::uint64_t> first_seq(kClients + 1);
  for (int i = 0; i <= kClients; ++i) first_seq[i] = enable_seq + 10 + i * 1'000'000ULL;
  std::atomic<int> senders_done{0};
  std::vector<std::thread> senders;
  for (int i = 0; i < kClients; ++i) {
    senders.emplace_back([&, i] {
      for (int k = 0; k < kCommands; ++k) {
        tau_msg_Command c{};
        switch (k % 3) {
          case 0:  // 1 mm moves there and back, queued behind each other
            c = make(tau_msg_COMMAND_MOVE_TO);
            c.target[0] = (k / 3) % 2 == 0 ? x0 - 0.001 : x0;
            break;
          case 1:
            c = make(tau_msg_COMMAND_SET_OVERRIDE);
            c.fraction = 1.0;
            break;
          default: c = make(99); break;
        }
        c.seq = first_seq[i] + static_cast<std::uint64_t>(k);
        send(*cells[i], c);
        sent[i].insert(c.seq);
      }
      ++senders_done;
    });
  }
  std::thread flooder([&] {
    std::uint64_t seq = first_seq[kClients];
    while (senders_done.load() < kClients) {
      tau_msg_Command c = make(99);
      c.seq = seq++;
      send(*cells[kClients], c);
      sent[kClients].insert(c.seq);
    }
  });
  for (auto& t : senders) t.join();
  flooder.join();

  // Exactly one reply per command, each to its own client.
  for (int i = 0; i <= kClients; ++i) {
    const std::size_t expected = sent[i].size() + (i == 0 ? 1 : 0);
    EXPECT_TRUE(collectors[i]->wait_for(expected, std::chrono::seconds(60)))
        << "client " << i << ": " << collectors[i]->count() << " of " << expected << " replies";
  }
  std::map<std::pair<std::uint32_t, std::uint64_t>, bool> accepted_moves;
  int accepted = 0;
  int rejected = 0;
  for (int i = 0; i <= kClients; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(i == 0 ? 300 : 0));  // any extra
    collectors[i]->stop();
    std::set<std::uint64_t> answered;
    for (const tau_msg_CommandReply& r : collectors[i]->replies()) {
      EXPECT_EQ(r.client_id, cells[i]->client_id()) << "client " << i << " got another's reply";
      EXPECT_TRUE(answered.insert(r.seq).second) << "client " << i << ": two replies to " << r.seq;
      EXPECT_FALSE(r.busy) << r.reason;
      r.accepted ? ++accepted : ++rejected;
      if (r.accepted && i < kClients && (r.seq - first_seq[i]) % 3 == 0 && r.seq != enable_seq) {
        accepted_moves[{r.client_id, r.seq}] = false;
      }
    }
    if (i == 0) answered.erase(enable_seq);
    EXPECT_EQ(answered, sent[i]) << "client " << i << ": unanswered or foreign seqs";
  }
  // On the wire: the owner's partition carried the owner's replies and no other's.
  const auto wire_deadline = Clock::now() + std::chrono::seconds(30);
  // (The ENABLE's reply may precede the tap's match: not counted.)
  std::map<std::uint32_t, int> wire = tap.take_all(enable_seq);
  while (wire[owner.client_id()] < kCommands && Clock::now() < wire_deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    wire = tap.take_all(enable_seq);
  }
  EXPECT_EQ(wire.size(), 1U) << "replies to other clients in the owner's partition";
  EXPECT_EQ(wire[owner.client_id()], kCommands);

  // Every accepted move ends in MOVE_DONE or MOVE_CANCELLED; no gap at the monitor.
  std::vector<tau_msg_Event> events;
  const auto moves_deadline = Clock::now() + std::chrono::seconds(60);
  std::size_t ended = 0;
  while (Clock::now() < moves_deadline) {
    events = monitor.events();
    ended = 0;
    for (auto& [key, done] : accepted_moves) done = false;
    for (const tau_msg_Event& e : events) {
      if (e.kind != tau_msg_EVENT_MOVE_DONE && e.kind != tau_msg_EVENT_MOVE_CANCELLED) continue;
      const auto it = accepted_moves.find({e.client_id, e.seq});
      if (it != accepted_moves.end() && !it->second) {
        it->second = true;
        ++ended;
      }
    }
    if (ended == accepted_moves.size()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(ended, accepted_moves.size()) << "accepted moves without MOVE_DONE / MOVE_CANCELLED";
  ASSERT_FALSE(events.empty());
  std::uint64_t gaps = 0;
  for (std::size_t k = 1; k < events.size(); ++k) {
    EXPECT_EQ(events[k].number, events[k - 1].number + 1) << "event gap after #"
                                                         << events[k - 1].number;
    if (events[k].number != events[k - 1].number + 1) ++gaps;
  }
  EXPECT_EQ(gaps, 0U);

  // A fault, then 1000 rejections: a participant that joins now gets the current fault at once.
  robot.inject_fault();
  ASSERT_TRUE(wait_status(monitor.cell(), tau_msg_MODE_FAULT, st, std::chrono::seconds(30)));
  const std::uint64_t fault_event = st.fault_event;
  EXPECT_NE(fault_event, 0U);
  ReplyCollector flood_replies(*cells[kClients]);
  std::uint64_t seq = first_seq[kClients] + 900'000;
  for (int k = 0; k < 1000; ++k) {
    tau_msg_Command c = make(99);
    c.seq = seq++;
    send(*cells[kClients], c);
  }
  EXPECT_TRUE(flood_replies.wait_for(1000, std::chrono::seconds(60)));
  tau::cell::CellEndpoint late(config, tau::dds::Role::kMonitor);
  const auto status = late.next_status(10000);
  ASSERT_TRUE(status.has_value()) << "a late joiner got no status";
  EXPECT_EQ(status->mode, tau_msg_MODE_FAULT);
  EXPECT_EQ(status->fault_code, kInjectedFault);
  EXPECT_EQ(status->fault_node, 2U);
  EXPECT_EQ(std::string(status->fault_text).rfind("node 2: ", 0), 0U) << status->fault_text;
  EXPECT_EQ(status->fault_event, fault_event);
  EXPECT_GE(status->last_event, fault_event);
  const auto late_state = late.next_state(10000);
  ASSERT_TRUE(late_state.has_value());
  EXPECT_EQ(late_state->mode, tau_msg_MODE_FAULT);
  EXPECT_EQ(late_state->fault_code, kInjectedFault);
  EXPECT_EQ(late_state->replies_dropped, 0U);
  // The fault event itself reached the monitor that kept up, in its place.
  bool fault_seen = false;
  for (const tau_msg_Event& e : monitor.events()) {
    fault_seen = fault_seen || (e.number == fault_event && e.kind == tau_msg_EVENT_FAULT);
  }
  EXPECT_TRUE(fault_seen);

  // Its event history is the last 64 (rejections): the fault is no longer among them.
  const auto first_late = late.next_event(10000);
  ASSERT_TRUE(first_late.has_value());
  EXPECT_GT(first_late->number, fault_event);

  const tau::service::MiddlewareCounters n = robot.stop();
  const std::size_t flood = sent[kClients].size();
  std::printf("load: %d clients x %d mixed + %zu flooded: %d accepted, %d rejected, %zu moves "
              "accepted and ended, %zu events without a gap; late joiner: fault #%llu after "
              "1000 rejections (its event history starts at #%llu)\n",
              kClients, kCommands, flood, accepted, rejected, accepted_moves.size(),
              events.size(), static_cast<unsigned long long>(fault_event),
              static_cast<unsigned long long>(first_late->number));
  std::printf("middleware: %llu replies and %llu events had to wait for a reader, %llu "
              "commands held meanwhile, %llu events dropped\n",
              static_cast<unsigned long long>(n.replies_deferred),
              static_cast<unsigned long long>(n.events_deferred),
              static_cast<unsigned long long>(n.commands_deferred),
              static_cast<unsigned long long>(n.events_dropped));
  EXPECT_EQ(n.events_dropped, 0U);
}

// First in this file: it forks before the process has any DDS entity.
TEST(CellLoad, FourMixedClientsAndAFlooderAgainstARobotInAnotherProcess) {
  const tau::dds::BridgeConfig config = unique_config("mixed_ipc");
  ForkedRobot robot(config);
  ASSERT_TRUE(robot.started());
  mixed_load(config, robot);
}

TEST(CellLoad, FourMixedClientsAndAFlooderEveryReplyNoEventGapLateJoinerSeesTheFault) {
  const tau::dds::BridgeConfig config = unique_config("mixed");
  InProcessRobot robot(config);
  mixed_load(config, robot);
}

// A client that does not take its replies: the robot's writes to it wait (its reader is full),
// nothing is dropped, its further commands are held meanwhile, and another client is not held
// up. Once it reads, it gets every reply, in order.
TEST(CellLoad, AClientThatDoesNotReadItsRepliesHoldsUpOnlyItselfAndLosesNone) {
  const tau::dds::BridgeConfig config = unique_config("slow");
  Robot robot(config);
  constexpr std::uint32_t kSlowId = 0x5107;
  constexpr int kSlowCommands = 60;
  tau::dds::Participant slow(config);
  dds_qos_t* sq = dds_create_qos();
  const std::string partition = tau::dds::reply_partition(config.robot_id, kSlowId);
  const char* names[1] = {partition.c_str()};
  dds_qset_partition(sq, 1, names);
  const dds_entity_t sub = dds_create_subscriber(slow.handle(), sq, nullptr);
  dds_delete_qos(sq);
  dds_qos_t* rq = dds_create_qos();
  dds_qset_reliability(rq, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(rq, DDS_HISTORY_KEEP_ALL, 0);
  dds_qset_resource_limits(rq, 4, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);  // full at once
  const dds_entity_t reader = dds_create_reader(sub, slow.reply_topic(), rq, nullptr);
  dds_delete_qos(rq);
  ASSERT_GT(reader, 0);
  dds_qos_t* wq = dds_create_qos();
  dds_qset_reliability(wq, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  dds_qset_history(wq, DDS_HISTORY_KEEP_ALL, 0);
  const dds_entity_t writer = dds_create_writer(slow.handle(), slow.command_topic(), wq, nullptr);
  dds_delete_qos(wq);
  ASSERT_GT(writer, 0);
  tau::cell::CellEndpoint other(config);
  ASSERT_TRUE(other.wait_for_robot(20000));
  dds_publication_matched_status_t pm{};
  const auto match_deadline = Clock::now() + std::chrono::seconds(20);
  while (pm.current_count == 0 && Clock::now() < match_deadline) {
    ASSERT_EQ(dds_get_publication_matched_status(writer, &pm), DDS_RETCODE_OK);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(pm.current_count, 1U);
  for (int k = 0; k < kSlowCommands; ++k) {
    tau_msg_Command c = make(tau_msg_COMMAND_SET_OVERRIDE);
    c.robot_id = config.robot_id;
    c.client_id = kSlowId;
    c.protocol_version = tau_msg_PROTOCOL_VERSION;
    c.fraction = 1.0;
    c.seq = 1000 + static_cast<std::uint64_t>(k);
    ASSERT_EQ(dds_write(writer, &c), DDS_RETCODE_OK);
  }
  // The other client is answered meanwhile, command by command.
  for (int k = 0; k < 50; ++k) {
    tau_msg_Command c = make(tau_msg_COMMAND_SET_OVERRIDE);
    c.fraction = 1.0;
    const std::uint64_t seq = other.send(c);
    ASSERT_TRUE(other.wait_reply(seq, 10000).has_value()) << "held up by the slow client";
  }
  // Now the slow client reads: every reply, once, in order.
  std::vector<std::uint64_t> got;
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (got.size() < static_cast<std::size_t>(kSlowCommands) && Clock::now() < deadline) {
    tau_msg_CommandReply r{};
    void* samples[1] = {&r};
    dds_sample_info_t info{};
    if (dds_take(reader, samples, &info, 1, 1) == 1) {
      if (info.valid_data) got.push_back(r.seq);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kSlowCommands));
  for (int k = 0; k < kSlowCommands; ++k) EXPECT_EQ(got[k], 1000U + static_cast<unsigned>(k));
  robot.stop();
  const auto& n = robot.counters();
  EXPECT_GT(n.replies_deferred, 0U) << "the slow reader never made a reply wait";
  EXPECT_GT(n.commands_deferred, 0U);
  std::printf("slow client: %d replies all delivered; %llu replies waited, %llu commands held\n",
              kSlowCommands, static_cast<unsigned long long>(n.replies_deferred),
              static_cast<unsigned long long>(n.commands_deferred));
}

// Deliverable 4's numbers: 8 clients, 100 commands each. What one client's participant receives
// on the reply topic in its own partition (now) against what a reader of every partition gets
// (what each client received before, when all replies went to every reply reader).
TEST(CellLoad, EachOfEightClientsReceivesOnlyItsOwnReplies) {
  const tau::dds::BridgeConfig config = unique_config("eight");
  Robot robot(config);
  constexpr int kClients = 8;
  constexpr int kCommands = 100;
  std::vector<std::unique_ptr<tau::cell::CellEndpoint>> cells;
  for (int i = 0; i < kClients; ++i) {
    cells.push_back(std::make_unique<tau::cell::CellEndpoint>(config));
    ASSERT_TRUE(cells.back()->wait_for_robot(20000));
  }
  PartitionTap own(config, tau::dds::reply_partition(config.robot_id, cells[0]->client_id()));
  PartitionTap all(config, "reply." + std::to_string(config.robot_id) + ".*");
  ASSERT_TRUE(own.ok());
  ASSERT_TRUE(all.ok());
  std::vector<std::thread> threads;
  std::atomic<int> answered{0};
  for (int i = 0; i < kClients; ++i) {
    threads.emplace_back([&, i] {
      for (int k = 0; k < kCommands; ++k) {
        tau_msg_Command c = make(tau_msg_COMMAND_SET_OVERRIDE);
        c.fraction = 1.0;
        const std::uint64_t seq = cells[i]->send(c);
        if (cells[i]->wait_reply(seq, 30000)) ++answered;
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(answered.load(), kClients * kCommands);
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  std::map<std::uint32_t, int> seen_all = all.take_all();
  std::map<std::uint32_t, int> seen_own = own.take_all();
  auto total = [](const std::map<std::uint32_t, int>& m) {
    int n = 0;
    for (const auto& [id, count] : m) n += count;
    return n;
  };
  while ((total(seen_all) < kClients * kCommands || total(seen_own) < kCommands) &&
         Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    seen_all = all.take_all();
    seen_own = own.take_all();
  }
  EXPECT_EQ(total(seen_own), kCommands);
  EXPECT_EQ(seen_own.size(), 1U);
  EXPECT_EQ(total(seen_all), kClients * kCommands);
  std::printf("8 clients x %d commands: a client's partition carried %d replies (%zu bytes of "
              "payload); all partitions together %d (what each client received before)\n",
              kCommands, total(seen_own), static_cast<std::size_t>(total(seen_own)) *
                                              sizeof(tau_msg_CommandReply),
              total(seen_all));
}

}  // namespace
