// End to end: the real tau-controller binary, three fake CiA 402 drives on a real vcan bus
// (in-process tau::fake::DriveRunner, so faults can be injected), and this test as the cell
// controller over Cyclone DDS on loopback. Runs through tools/vcan-run (host, UML or QEMU).
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tau-cell/endpoint.hpp"
#include "tau/calib/calibration.hpp"
#include "tau/can/socketcan.hpp"
#include "tau/canopen/units.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/dds/dds.hpp"
#include "tau/fake/runner.hpp"
#include "tau/kin/full_model.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/loop/config.hpp"
#include "tau/loop/faults.hpp"

extern char** environ;

namespace {

using Clock = std::chrono::steady_clock;

std::string interface_name() {
  const char* env = std::getenv("TAU_CAN_IFACE");
  return env != nullptr ? env : "vcan0";
}

// The controller (or another program: tau-cell) as a child process.
class ControllerProcess {
 public:
  explicit ControllerProcess(const std::vector<std::string>& args,
                             const char* program = TAU_CONTROLLER_BIN) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(program));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, program, nullptr, nullptr, argv.data(), environ) != 0) {
      pid_ = -1;
    }
  }
  ~ControllerProcess() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  [[nodiscard]] bool started() const { return pid_ > 0; }
  void signal(int sig) const { ::kill(pid_, sig); }
  // Exit status, or nullopt if it did not exit within timeout_ms.
  std::optional<int> wait_exit(int timeout_ms) {
    const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
    while (Clock::now() < deadline) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return std::nullopt;
  }
  [[nodiscard]] bool running() {
    int status = 0;
    return ::waitpid(pid_, &status, WNOHANG) == 0;
  }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
};

class CellE2E : public ::testing::Test {
 protected:
  // The controller runs with the master's default scale (the test's configuration sets none).
  static inline const double kCountsPerRad = tau::canopen::AxisScale{}.counts_per_rad;

  void SetUp() override { start(""); }

  // Writes the configuration (plus `extra`, e.g. a [robot] section) and starts the fake
  // drives, the controller and the DDS cell client.
  /// `drives_extra`: more [drives] keys; `initial_counts`: the fake drives' positions at start.
  void start(const std::string& extra, const std::string& drives_extra = "",
             const std::vector<std::int32_t>& initial_counts = {}) {
    // A UML guest on a shared 2-core machine is far from real time: 250 Hz and generous
    // supervision times keep the test about function, not about this host's latency.
    config_path_ = "/tmp/tau-e2e-" + std::to_string(::getpid()) + ".toml";
    std::ofstream(config_path_) << "[can]\ninterface = \"" << interface_name() << "\"\n"
                                << "tpdo_timeout_cycles = 50\n"
                                << "drive_consumer_timeout_ms = 3000\nsdo_timeout_ms = 1000\n"
                                << "drive_sync_supervision = false\n"
                                << "[drives]\nfeedback_max_missed_syncs = 10\n"
                                << "heartbeat_timeout_ms = 2000\n"
                                << drives_extra << "[rt]\npriority = 20\n"
                                << "[loop]\nrate_hz = 250\n"
                                << "following_window_rad = 0.05\nfeedback_loss_cycles = 50\n"
                                // A guest's loop comes late now and then (QEMU/TCG beside a
                                // busy core: up to 18 of 64 cycles): 0 unless a test sets it.
                                << "overrun_burst = " << overrun_burst_ << "\n"
                                << "enable_timeout_s = 20\n"
                                // tau-cell's pacing in an emulated guest (QEMU without KVM,
                                // the other core busy) stalls for 0.1 s and more: a stream
                                // needs that much buffer not to starve.
                                << "[motion]\nstream_delay_s = 0.5\n"
                                // A stop from 0.05 m/s takes 0.2 s (50 cycles): long enough
                                // to see its ramp in the drives' target log.
                                << "stop_decel_m_s2 = 0.25\n"
                                << "[dds]\nstate_rate_hz = 25\ntopic_prefix = \"" << prefix()
                                << "\"\n"
                                << extra;
    // The fake drives stand in for hardware: their thread (created below, inheriting this
    // policy) runs above the controller's loop (SCHED_FIFO 30 vs 20), so a starved guest
    // delays the controller, not the drives. Without the privilege both stay SCHED_OTHER.
    sched_param param{};
    param.sched_priority = 30;
    fifo_ = ::sched_setscheduler(0, SCHED_FIFO, &param) == 0;
    tau::fake::RunnerOptions options;
    options.drive.motor.max_velocity_counts_per_s = motor_max_velocity_;
    options.drive.motor.max_acceleration_counts_per_s2 = 4e8;
    options.initial_positions_counts = initial_counts;
    drives_ = std::make_unique<tau::fake::DriveRunner>(interface_name(),
                                                    std::vector<std::uint8_t>{1, 2, 3}, options);
    drives_->start();
    controller_ = std::make_unique<ControllerProcess>(std::vector<std::string>{"-c", config_path_});
    ASSERT_TRUE(controller_->started()) << "could not start " << TAU_CONTROLLER_BIN;
    tau::dds::BridgeConfig bc;
    bc.topic_prefix = prefix();
    cell_ = std::make_unique<tau::cell::CellEndpoint>(bc);
    ASSERT_TRUE(cell_->wait_for_robot(30000)) << "the controller did not come up on DDS";
  }

  void TearDown() override {
    cell_.reset();
    controller_.reset();
    if (drives_) drives_->stop();
    if (fifo_) {
      sched_param param{};
      ::sched_setscheduler(0, SCHED_OTHER, &param);
    }
    std::remove(config_path_.c_str());
  }

  std::string prefix() const { return "e2e" + std::to_string(::getpid()); }

  tau_msg_CommandReply command(std::int32_t kind, double x = 0, double y = 0, double z = 0,
                               double speed = 0, double accel = 0) {
    tau_msg_Command c{};
    c.kind = kind;
    c.target[0] = x;
    c.target[1] = y;
    c.target[2] = z;
    c.max_speed = speed;
    c.max_accel = accel;
    return command(c);
  }
  tau_msg_CommandReply command(tau_msg_Command c) {
    last_seq_ = cell_->send(c);
    const auto r = cell_->wait_reply(last_seq_, 10000);
    EXPECT_TRUE(r.has_value()) << "no reply";
    return r.value_or(tau_msg_CommandReply{});
  }

  // Waits for a state in `mode` that has seen the last command; nullopt on timeout.
  // The cell heartbeats meanwhile, as a cell must while the robot moves on its command.
  std::optional<tau_msg_RobotState> wait_mode(std::int32_t mode, int timeout_ms) {
    const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
    std::optional<tau_msg_RobotState> last;
    while (Clock::now() < deadline) {
      cell_->heartbeat();
      const auto s = cell_->next_state(100);
      if (!s) continue;
      last = s;
      if (s->last_command_seq >= last_seq_ && s->mode == mode) return s;
    }
    if (last) {
      ADD_FAILURE() << "mode " << last->mode << " instead of " << mode << ", fault '"
                    << last->fault_text << "'";
    }
    return std::nullopt;
  }

  // True once every drive stands on its last latched target (the motor model settles on it
  // exactly); a condition, so a slow guest only takes longer.
  bool wait_settled(int timeout_ms) const {
    const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
    while (Clock::now() < deadline) {
      bool settled = true;
      for (std::uint8_t node = 1; node <= 3; ++node) {
        const auto snap = drives_->snapshot(node);
        settled = settled && snap.position_actual_counts == snap.latched_target_counts;
      }
      if (settled) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

  // What `node` latched since `since_ns` (CLOCK_MONOTONIC, the drives' and this test's clock),
  // in order; superseded RPDOs (never in effect) are left out.
  std::vector<tau::fake::TargetRecord> latched_since(std::uint8_t node, std::int64_t since_ns) const {
    std::vector<tau::fake::TargetRecord> out;
    for (const auto& r : drives_->targets(node)) {
      if (!r.superseded && r.rx_time_ns >= since_ns) out.push_back(r);
    }
    return out;
  }
  static std::int64_t monotonic_ns() {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
  }
  // How a stop looks in `node`'s target log (README "Stop categories"): the target's step per
  // latched RPDO while cruising (the median of those from `cruise_ns` to `stop_ns`), the last
  // step before the first controlword other than Enable operation (0x000F) and that
  // controlword (0x000F: none), and the steps after `stop_ns` that moved, slower than cruising.
  struct StopShape {
    double cruise_step = 0.0;
    double last_step = 0.0;
    unsigned first_other_controlword = 0x000F;
    int slowing_steps = 0;
    std::string around;  ///< the records from the stop on, for a failure's message
  };
  StopShape stop_shape(std::int64_t cruise_ns, std::int64_t stop_ns, std::uint8_t node = 1) const {
    const std::vector<tau::fake::TargetRecord> log = latched_since(node, cruise_ns);
    StopShape s;
    std::vector<double> cruise;
    for (std::size_t i = 1; i < log.size(); ++i) {
      if ((log[i].controlword & 0x008F) != 0x000F) {
        s.first_other_controlword = log[i].controlword;
        break;
      }
      const double step =
          std::abs(static_cast<double>(log[i].target_counts) - log[i - 1].target_counts);
      if (log[i].rx_time_ns < stop_ns) cruise.push_back(step);
      s.last_step = step;
    }
    if (!cruise.empty()) {
      std::sort(cruise.begin(), cruise.end());
      s.cruise_step = cruise[cruise.size() / 2];
    }
    int slowing = 0;  // of the moving steps after the stop, those slower than cruising
    for (std::size_t i = 1; i < log.size() && (log[i].controlword & 0x008F) == 0x000F; ++i) {
      const double step =
          std::abs(static_cast<double>(log[i].target_counts) - log[i - 1].target_counts);
      if (log[i].rx_time_ns >= stop_ns && step > 0.0 && step < 0.7 * s.cruise_step) ++slowing;
    }
    s.slowing_steps = slowing;
    for (std::size_t i = 0; i < log.size() && s.around.size() < 2000; ++i) {
      if (log[i].rx_time_ns + 40'000'000 < stop_ns) continue;
      char line[96];
      std::snprintf(line, sizeof line, "\n  %+.1f ms cw 0x%04X target %d actual %d",
                    static_cast<double>(log[i].rx_time_ns - stop_ns) * 1e-6, log[i].controlword,
                    log[i].target_counts, log[i].actual_counts);
      s.around += line;
    }
    return s;
  }
  // A move along y at 0.05 m/s, cruising: returns the time from which node 1 cruised for at
  // least 6 latched RPDOs (conditions, so a slow guest only takes longer).
  std::int64_t cruise_to(double y) {
    const auto r = command(tau_msg_COMMAND_MOVE_TO, 1.35, y, 0.0, 0.05);
    EXPECT_TRUE(r.accepted) << r.reason;
    const auto moving = wait_mode(tau_msg_MODE_MOVING, 20000);
    EXPECT_TRUE(moving.has_value());
    const double y0 = moving ? moving->tcp_command_m[1] : 0.0;
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < deadline) {  // past the acceleration (1.25 mm at 1 m/s²)
      cell_->heartbeat();
      const auto st = cell_->next_state(100);
      if (st && std::abs(st->tcp_command_m[1] - y0) > 0.01) break;
    }
    const std::int64_t from = monotonic_ns();
    while (Clock::now() < deadline && latched_since(1, from).size() < 7) {
      cell_->heartbeat();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return from;
  }

  // A category 0 stop as `nodes` saw it (README "Stop categories"): cruising up to the stop,
  // then Disable voltage (0x0000) as the first other controlword, no ramp before it.
  void expect_category0_at(std::int64_t cruise_ns, std::int64_t stop_ns,
                           std::initializer_list<std::uint8_t> nodes) const {
    for (const std::uint8_t node : nodes) {
      SCOPED_TRACE("node " + std::to_string(node));
      const StopShape s = stop_shape(cruise_ns, stop_ns, node);
      EXPECT_GT(s.cruise_step, 0.0) << "not cruising before the stop" << s.around;
      EXPECT_EQ(s.first_other_controlword, 0x0000U) << "Disable voltage at once" << s.around;
      EXPECT_GT(s.last_step, 0.3 * s.cruise_step)
          << "a ramp before the power went: not category 0" << s.around;
    }
  }
  // The FAULT state: a category 0 stop whose text names `what`; then its FAULT event, category 0.
  void expect_category0_fault(const std::optional<tau_msg_RobotState>& fault, const char* what) {
    ASSERT_TRUE(fault.has_value());
    EXPECT_EQ(fault->stop_category, 0);
    EXPECT_NE(std::string(fault->fault_text).find(what), std::string::npos) << fault->fault_text;
    expect_stop_event(tau_msg_EVENT_FAULT, 0);
  }
  // The events so far hold one of `kind`, and each of them names `category`.
  void expect_stop_event(std::int32_t kind, std::int16_t category) {
    bool seen = false;
    while (auto e = cell_->next_event(500)) {
      if (e->kind != kind) continue;
      seen = true;
      EXPECT_EQ(e->stop_category, category) << "event " << kind << ": " << e->text;
    }
    EXPECT_TRUE(seen) << "no event of kind " << kind;
  }

  double motor_max_velocity_ = 4e7;  ///< the fake drives' motors [counts/s], before start()
  int overrun_burst_ = 0;            ///< [loop] overrun_burst, before start()
  std::string config_path_;
  std::unique_ptr<tau::fake::DriveRunner> drives_;
  std::unique_ptr<ControllerProcess> controller_;
  std::unique_ptr<tau::cell::CellEndpoint> cell_;
  std::uint64_t last_seq_ = 0;
  bool fifo_ = false;
};

TEST_F(CellE2E, EnableAndMoveOverDdsAndCan) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  const auto holding = wait_mode(tau_msg_MODE_HOLDING, 20000);
  ASSERT_TRUE(holding.has_value());
  // No jump on enabling: every target the drives got so far equals their power-on position 0.
  for (std::uint8_t node = 1; node <= 3; ++node) {
    const auto targets = drives_->targets(node);
    ASSERT_FALSE(targets.empty()) << "node " << int(node) << " received no target";
    for (const auto& t : targets) EXPECT_EQ(t.target_counts, 0) << "node " << int(node);
  }

  const double goal[3] = {1.25, 0.3, -0.15};
  const auto r = command(tau_msg_COMMAND_MOVE_TO, goal[0], goal[1], goal[2], 0.3);
  ASSERT_TRUE(r.accepted) << r.reason;
  const auto done = wait_mode(tau_msg_MODE_HOLDING, 30000);
  ASSERT_TRUE(done.has_value());
  // Let the drives settle on the last target, then read the state again.
  ASSERT_TRUE(wait_settled(20000)) << "the drives did not reach their last targets";
  std::optional<tau_msg_RobotState> s;
  for (int i = 0; i < 5; ++i) {
    cell_->heartbeat();
    s = cell_->next_state(2000);
  }
  ASSERT_TRUE(s.has_value());
  double err2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    err2 += std::pow(s->tcp_command_m[i] - goal[i], 2);
  }
  EXPECT_LT(std::sqrt(err2), 1e-9) << "commanded TCP is not the goal";
  err2 = 0.0;
  for (int i = 0; i < 3; ++i) err2 += std::pow(s->tcp_actual_m[i] - goal[i], 2);
  // One count is 0.13 µm at this radius; the motor model settles on the target exactly.
  EXPECT_LT(std::sqrt(err2), 1e-6) << "TCP from the drives' actual positions misses the goal";
  // The drives hold the joint setpoints the controller computed, in counts.
  const auto theta = tau::kin::nominal_ik(tau::kin::reference_geometry(),
                                          tau::kin::Vec3(goal[0], goal[1], goal[2]));
  ASSERT_EQ(theta.status, tau::kin::Status::kOk);
  for (std::uint8_t node = 1; node <= 3; ++node) {
    const auto snap = drives_->snapshot(node);
    EXPECT_NEAR(snap.position_actual_counts, theta.theta_rad[node - 1] * kCountsPerRad, 1.0);
  }

  // Diagnostics once a second: the loop's timing and the bus, per drive (the third sample: the
  // first seconds include the start-up).
  std::optional<tau_msg_Diagnostics> d;
  for (int i = 0; i < 3; ++i) {
    cell_->heartbeat();
    d = cell_->next_diagnostics(5000);
    ASSERT_TRUE(d.has_value()) << "no diagnostics";
  }
  EXPECT_GT(d->cycles, 0U);
  EXPECT_GT(d->latency_max_ns, 0);
  EXPECT_GE(d->latency_p99_ns, d->latency_p50_ns);
  EXPECT_GE(d->latency_max_ns, d->latency_p99_ns);
  EXPECT_GT(d->compute_p50_ns, 0);
  EXPECT_GT(d->can_tx_frames, 0U);
  EXPECT_GT(d->can_rx_frames, 0U);
  EXPECT_GT(d->bus_load_percent, 0.0);
  EXPECT_LT(d->bus_load_percent, 100.0);
  EXPECT_GT(d->commands, 0U);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(d->drives[i].node_id, i + 1);
  std::printf("diagnostics: latency p50 %lld us p99 %lld us max %lld us, compute p50 %lld us "
              "p99 %lld us, bus load %.1f %%\n",
              static_cast<long long>(d->latency_p50_ns / 1000),
              static_cast<long long>(d->latency_p99_ns / 1000),
              static_cast<long long>(d->latency_max_ns / 1000),
              static_cast<long long>(d->compute_p50_ns / 1000),
              static_cast<long long>(d->compute_p99_ns / 1000), d->bus_load_percent);

  // An unsafe move is refused with a reason and nothing moves.
  const auto bad = command(tau_msg_COMMAND_MOVE_TO, 1.8, 0.0, 0.0);
  EXPECT_FALSE(bad.accepted);
  EXPECT_STREQ(bad.reason, "target outside the workspace");
  // A kind this controller does not know is answered, not dropped.
  const auto unknown = command(99);
  EXPECT_FALSE(unknown.accepted);
  EXPECT_STREQ(unknown.reason, "unknown command kind 99");
}

TEST_F(CellE2E, DriveFaultIsReportedAndCleared) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  drives_->inject(2, tau::fake::InjectFault{0x2310});
  const auto fault = wait_mode(tau_msg_MODE_FAULT, 10000);
  ASSERT_TRUE(fault.has_value());
  EXPECT_NE(fault->fault_code, 0U);
  EXPECT_EQ(std::string(fault->fault_text).rfind("node 2: ", 0), 0U) << fault->fault_text;
  EXPECT_EQ(fault->fault_code >> 24, 2U) << "fault attributed to the wrong node: "
                                         << fault->fault_text;
  // The diagnostics name the EMCY (the newest first) of node 2.
  bool emcy_seen = false;
  for (int i = 0; i < 5 && !emcy_seen; ++i) {
    const auto d = cell_->next_diagnostics(3000);
    ASSERT_TRUE(d.has_value()) << "no diagnostics within 3 s";
    emcy_seen = d->drives[1].node_id == 2 && d->drives[1].emcy_history[0] == 0x2310 &&
                d->drives[1].emcy_count >= 1;
  }
  EXPECT_TRUE(emcy_seen) << "the EMCY 0x2310 of node 2 is not in the diagnostics";
  // Enabling is refused until the fault is reset.
  EXPECT_FALSE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(command(tau_msg_COMMAND_FAULT_RESET).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_DISABLED, 10000).has_value());
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
}

// Issue 28 item 1: each stop category as the drives see it (README "Stop categories"), in node
// 1's target log: STOP (category 2) decelerates on the path and keeps Enable operation;
// DISABLE (1) decelerates, then Disable operation; a drive's EMCY (0) cuts the power at speed
// with Disable voltage in the next RPDO, no ramp. The state and the events name the category.
TEST_F(CellE2E, EachStopCategoryIsWhatTheDrivesSee) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  {
    SCOPED_TRACE("STOP: category 2");
    const std::int64_t cruise = cruise_to(0.3);
    const std::int64_t stop = monotonic_ns();
    ASSERT_TRUE(command(tau_msg_COMMAND_STOP).accepted);
    const auto held = wait_mode(tau_msg_MODE_HOLDING, 20000);
    ASSERT_TRUE(held.has_value());
    ASSERT_TRUE(wait_settled(20000));
    EXPECT_EQ(held->stop_category, 2);
    const StopShape s = stop_shape(cruise, stop);
    EXPECT_GT(s.cruise_step, 0.0);
    EXPECT_EQ(s.first_other_controlword, 0x000FU)
        << "power kept: Enable operation throughout" << s.around;
    EXPECT_GE(s.slowing_steps, 3) << "no ramp on the path" << s.around;
    EXPECT_EQ(s.last_step, 0.0) << "not at rest";
  }
  {
    SCOPED_TRACE("DISABLE: category 1");
    const std::int64_t cruise = cruise_to(-0.1);
    const std::int64_t stop = monotonic_ns();
    ASSERT_TRUE(command(tau_msg_COMMAND_DISABLE).accepted);
    const auto disabled = wait_mode(tau_msg_MODE_DISABLED, 20000);
    ASSERT_TRUE(disabled.has_value());
    EXPECT_EQ(disabled->stop_category, 1);
    const StopShape s = stop_shape(cruise, stop);
    EXPECT_EQ(s.first_other_controlword, 0x0007U) << "Disable operation, once at rest" << s.around;
    EXPECT_GE(s.slowing_steps, 3) << "no ramp on the path before the power went" << s.around;
    EXPECT_LT(s.last_step, 0.2 * s.cruise_step) << "power removed before the arm was at rest";
  }
  {
    SCOPED_TRACE("a drive's EMCY: category 0");
    ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
    ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
    const std::int64_t cruise = cruise_to(0.3);
    const std::int64_t stop = monotonic_ns();
    drives_->inject(2, tau::fake::InjectFault{0x2310});
    const auto fault = wait_mode(tau_msg_MODE_FAULT, 20000);
    ASSERT_TRUE(fault.has_value());
    EXPECT_EQ(fault->stop_category, 0);
    const StopShape s = stop_shape(cruise, stop);
    EXPECT_EQ(s.first_other_controlword, 0x0000U) << "Disable voltage at once" << s.around;
    EXPECT_GT(s.last_step, 0.3 * s.cruise_step)
        << "a ramp before the power went: not category 0" << s.around;
    bool fault_event = false;
    while (auto e = cell_->next_event(500)) {
      if (e->kind == tau_msg_EVENT_FAULT) {
        fault_event = true;
        EXPECT_EQ(e->stop_category, 0);
      }
    }
    EXPECT_TRUE(fault_event);
  }
}

// Issue 28 item 1, the rows of the stop table not above (README "Stop categories"), each over
// vcan with its fault injected while node 1 cruises at 0.05 m/s: a drive's TPDO silence, its
// heartbeat lost, a following error, bus-off and the interface down are category 0 (Disable
// voltage to the drives still on the bus in the next RPDO, at speed, no ramp); a stale stream is
// category 2 by default and 1 when configured so (a ramp on the path, then holding or power off).
TEST_F(CellE2E, TpdoSilenceIsACategory0Stop) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::int64_t stop = monotonic_ns();
  drives_->inject(2, tau::fake::Silence{});  // a silent drive logs no target: 1 and 3 are seen
  const auto fault = wait_mode(tau_msg_MODE_FAULT, 20000);
  expect_category0_fault(fault, "drive silent");
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->fault_code >> 24, 2U) << fault->fault_text;
  expect_category0_at(cruise, stop, {1, 3});
}

TEST_F(CellE2E, AHeartbeatLostIsACategory0Stop) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::int64_t stop = monotonic_ns();
  drives_->inject(2, tau::fake::StopHeartbeat{});
  const auto fault = wait_mode(tau_msg_MODE_FAULT, 20000);  // heartbeat_timeout_ms = 2000
  expect_category0_fault(fault, "heartbeat lost");
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->fault_code >> 24, 2U) << fault->fault_text;
  expect_category0_at(cruise, stop, {1, 2, 3});
}

// The loop_fault row: a drive that leaves Operation enabled by itself while the arm moves
// (here its STO input, which this configuration does not name: no [drives]
// sto_statusword_bit, so it cannot be told from any other drop-out) is the loop's own fault
// 0xF0000006 "drive disabled", category 0: Disable voltage to the other drives at once.
TEST_F(CellE2E, ADriveThatLeftOperationEnabledIsACategory0LoopFault) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::int64_t stop = monotonic_ns();
  drives_->inject(2, tau::fake::SafeTorqueOff{true});
  const auto fault = wait_mode(tau_msg_MODE_FAULT, 20000);
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->fault_code, tau::loop::kFaultDriveDisabled) << fault->fault_text;
  EXPECT_EQ(fault->stop_category, 0);
  expect_stop_event(tau_msg_EVENT_FAULT, 0);
  expect_category0_at(cruise, stop, {1, 3});
}

// A following error as the drive reports it (statusword bit 13 and its EMCY 0x8611): motors
// slower (50000 counts/s) than the joints' setpoints at 0.05 m/s (about 390000 counts/s, 0.74
// rad/m) fall behind until the lag passes the drives' window (0x6065, 300000 counts here: below
// the loop's own [loop] following_window_rad of 0.05 rad, 534000 counts, so the drive is
// first). That takes about 0.04 m of path at full speed, and still less than the 0.3 m move
// when a slow guest plays the motion at a sixth of real time (late cycles advance it by two
// periods at most); motors at 250000 counts/s kept up with a guest below 63 % of real time.
class FollowingErrorCellE2E : public CellE2E {
 protected:
  void SetUp() override {
    motor_max_velocity_ = 5e4;
    start("", "following_error_window_counts = 300000\n");
  }
};

TEST_F(FollowingErrorCellE2E, AFollowingErrorIsACategory0Stop) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::int64_t stop = monotonic_ns();
  const auto fault = wait_mode(tau_msg_MODE_FAULT, 20000);
  // Its EMCY (0x8611, in the code's low 16 bits) may come a cycle before the statusword with
  // bit 13: the text then names the EMCY ("drive sent an emergency") of the same drive.
  expect_category0_fault(fault, "node ");
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->fault_code & 0xFFFFU, 0x8611U) << "not a following error: " << fault->fault_text;
  expect_category0_at(cruise, stop, {1, 2, 3});
}

// Bus-off as a CAN controller's driver reports it: an error frame (tools/cell/campaign.py
// "busoff"), here from a raw socket of the test's own on the interface.
TEST_F(CellE2E, BusOffIsACategory0Stop) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::int64_t stop = monotonic_ns();
  tau::can::EndpointConfig raw;
  raw.interface = interface_name();
  tau::can::Endpoint injector(raw);
  can_frame e{};
  e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  e.len = CAN_ERR_DLC;
  ASSERT_EQ(injector.send(e), tau::can::TxStatus::kSent);
  const auto fault = wait_mode(tau_msg_MODE_FAULT, 20000);
  expect_category0_fault(fault, "CAN bus fault");
  expect_category0_at(cruise, stop, {1, 2, 3});
  e.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;  // the controller restarted: resettable again
  EXPECT_EQ(injector.send(e), tau::can::TxStatus::kSent);
}

// The interface down (tools/cell/campaign.py "ifdown"; the test runs as root in the guest):
// nothing reaches the drives while it is down, so the stop shows once it is up again: no ramp
// before the gap, and the first RPDO after it is Disable voltage, never Enable operation.
TEST_F(CellE2E, TheInterfaceDownIsACategory0Stop) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::string link = "ip link set " + interface_name();
  const std::int64_t stop = monotonic_ns();
  ASSERT_EQ(std::system((link + " down").c_str()), 0) << "needs root in the guest";
  std::optional<tau_msg_RobotState> fault = wait_mode(tau_msg_MODE_FAULT, 20000);
  const std::int64_t up = monotonic_ns();
  ASSERT_EQ(std::system((link + " up").c_str()), 0);
  expect_category0_fault(fault, "CAN bus fault");
  // Up again: wait until each drive latched an RPDO from after the gap.
  const auto deadline = Clock::now() + std::chrono::seconds(20);
  auto after_gap = [&] {
    for (std::uint8_t node = 1; node <= 3; ++node) {
      if (latched_since(node, up).empty()) return false;
    }
    return true;
  };
  while (Clock::now() < deadline && !after_gap()) {
    cell_->heartbeat();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(after_gap()) << "no RPDO reached the drives after the interface came up";
  expect_category0_at(cruise, stop, {1, 2, 3});
  for (std::uint8_t node = 1; node <= 3; ++node) {
    for (const auto& r : latched_since(node, up)) {
      EXPECT_NE(r.controlword & 0x008F, 0x000FU) << "node " << int(node) << ": Enable operation "
                                                 << "after the interface came up";
    }
  }
}

// A stream (this test's own client: STREAM_START, then its setpoints, heartbeating) that starves:
// 20 points a second from the TCP along +y, up to 0.05 m/s in 0.2 s and on for ~2.3 s, then no
// more. The stop brakes on the path from the stream's last velocity.
class StaleStreamCellE2E : public CellE2E {
 protected:
  void SetUp() override {}

  // Streams the path, waits for node 1 to cruise on it; returns the time it cruised from.
  std::int64_t stream_and_cruise() {
    EXPECT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
    const auto held = wait_mode(tau_msg_MODE_HOLDING, 20000);
    EXPECT_TRUE(held.has_value());
    if (!held) return 0;
    const auto r = command(tau_msg_COMMAND_STREAM_START);
    EXPECT_TRUE(r.accepted) << r.reason;
    double p[3] = {held->tcp_command_m[0], held->tcp_command_m[1], held->tcp_command_m[2]};
    const double y0 = p[1];
    constexpr double kDt = 0.05;
    constexpr double kSpeed = 0.05;
    constexpr double kAccel = 0.25;
    double v = 0.0;
    for (int k = 0; k <= 50; ++k) {  // 51 points: the controller buffers 64
      cell_->send_setpoint(k * kDt, p);
      const double v_next = std::min(kSpeed, v + kAccel * kDt);
      p[1] += 0.5 * (v + v_next) * kDt;
      v = v_next;
    }
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < deadline) {  // past the ramp (5 mm)
      cell_->heartbeat();
      const auto st = cell_->next_state(100);
      if (st && st->mode == tau_msg_MODE_STREAMING && st->tcp_command_m[1] - y0 > 0.01) break;
    }
    const std::int64_t from = monotonic_ns();
    while (Clock::now() < deadline && latched_since(1, from).size() < 7) {
      cell_->heartbeat();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return from;
  }
  // The stop's start in node 1's log: the first RPDO from `cruise_ns` on (after 7 cruising ones)
  // whose step is below 0.7 of the cruising step. The test cannot know when the last point
  // plays; the log shows it.
  std::int64_t slowing_from(std::int64_t cruise_ns) const {
    const std::vector<tau::fake::TargetRecord> log = latched_since(1, cruise_ns);
    std::vector<double> steps;
    for (std::size_t i = 1; i < log.size() && i <= 7; ++i) {
      steps.push_back(
          std::abs(static_cast<double>(log[i].target_counts) - log[i - 1].target_counts));
    }
    if (steps.empty()) return cruise_ns;
    std::sort(steps.begin(), steps.end());
    const double cruise_step = steps[steps.size() / 2];
    for (std::size_t i = 8; i < log.size(); ++i) {
      const double step =
          std::abs(static_cast<double>(log[i].target_counts) - log[i - 1].target_counts);
      if (step < 0.7 * cruise_step || (log[i].controlword & 0x008F) != 0x000F) {
        return log[i].rx_time_ns;
      }
    }
    return log.empty() ? cruise_ns : log.back().rx_time_ns;
  }
};

TEST_F(StaleStreamCellE2E, AStarvedStreamIsACategory2StopByDefault) {
  start("");
  const std::int64_t cruise = stream_and_cruise();
  const auto held = wait_mode(tau_msg_MODE_HOLDING, 30000);
  ASSERT_TRUE(held.has_value());
  ASSERT_TRUE(wait_settled(20000));
  EXPECT_EQ(held->stop_category, 2) << "[stops] stale_stream: 2 by default";
  expect_stop_event(tau_msg_EVENT_STREAM_ENDED, 2);
  const StopShape s = stop_shape(cruise, slowing_from(cruise));
  EXPECT_GT(s.cruise_step, 0.0) << s.around;
  EXPECT_EQ(s.first_other_controlword, 0x000FU) << "power kept: Enable operation" << s.around;
  EXPECT_GE(s.slowing_steps, 3) << "no ramp on the path" << s.around;
  EXPECT_EQ(s.last_step, 0.0) << "not at rest";
}

TEST_F(StaleStreamCellE2E, AStarvedStreamIsACategory1StopWhenConfiguredSo) {
  start("[stops]\nstale_stream = 1\n");
  const std::int64_t cruise = stream_and_cruise();
  const auto disabled = wait_mode(tau_msg_MODE_DISABLED, 30000);
  ASSERT_TRUE(disabled.has_value());
  EXPECT_EQ(disabled->stop_category, 1) << "[stops] stale_stream = 1";
  expect_stop_event(tau_msg_EVENT_STREAM_ENDED, 1);
  const StopShape s = stop_shape(cruise, slowing_from(cruise));
  EXPECT_GT(s.cruise_step, 0.0) << s.around;
  EXPECT_EQ(s.first_other_controlword, 0x0007U) << "Disable operation, once at rest" << s.around;
  EXPECT_GE(s.slowing_steps, 3) << "no ramp on the path before the power went" << s.around;
  EXPECT_LT(s.last_step, 0.2 * s.cruise_step) << "power removed before the arm was at rest";
}

// Issue 11, defect 1: a latched drive fault is recovered without restarting the controller.
TEST_F(CellE2E, ALatchedDriveFaultIsClearedOnceItsCauseIsGone) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  tau::fake::InjectFault latched{0x5530};
  latched.latched = true;
  drives_->inject(3, latched);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_FAULT, 10000).has_value());
  // The drive refuses the reset while its cause is there: the reply says so, after trying.
  const auto refused = command(tau_msg_COMMAND_FAULT_RESET);
  EXPECT_FALSE(refused.accepted);
  EXPECT_NE(std::string(refused.reason).find("still present"), std::string::npos)
      << refused.reason;
  EXPECT_NE(std::string(refused.reason).find("(node 3: "), std::string::npos)
      << "the refusal does not name the drive whose fault is present: " << refused.reason;
  std::printf("fault reset refused: %s\n", refused.reason);
  EXPECT_EQ(drives_->snapshot(3).power, tau::cia402::PowerState::kFault);
  drives_->inject(3, tau::fake::ClearInjections{});
  const auto cleared = command(tau_msg_COMMAND_FAULT_RESET);
  EXPECT_TRUE(cleared.accepted) << cleared.reason;
  ASSERT_TRUE(wait_mode(tau_msg_MODE_DISABLED, 10000).has_value());
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
}

// Issue 24: a drive that goes silent mid-move and answers again is cleared by ONE FAULT_RESET
// sent right after its cause went away, as a cell does it (no retry).
TEST_F(CellE2E, ASilentDriveIsRecoveredByOneFaultReset) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const auto move = command(tau_msg_COMMAND_MOVE_TO, 1.25, 0.3, -0.15, 0.05);
  ASSERT_TRUE(move.accepted) << move.reason;
  ASSERT_TRUE(wait_mode(tau_msg_MODE_MOVING, 10000).has_value());
  drives_->inject(3, tau::fake::Silence{});
  const auto fault = wait_mode(tau_msg_MODE_FAULT, 30000);
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->fault_code >> 24, 3U) << fault->fault_text;
  drives_->inject(3, tau::fake::ClearInjections{});
  const auto reset = command(tau_msg_COMMAND_FAULT_RESET);
  EXPECT_TRUE(reset.accepted) << reset.reason;
  ASSERT_TRUE(wait_mode(tau_msg_MODE_DISABLED, 10000).has_value());
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
}

// The shutdown row (SIGTERM), category 1 as node 1 saw it: cruising, a ramp on the path, then
// Disable operation once at rest, and the service exits 0.
TEST_F(CellE2E, SigtermIsACategory1StopOnThePath) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::int64_t stop = monotonic_ns();
  controller_->signal(SIGTERM);
  std::optional<int> rc;
  const auto deadline = Clock::now() + std::chrono::seconds(20);
  while (!rc && Clock::now() < deadline) {
    cell_->heartbeat();
    rc = controller_->wait_exit(20);
  }
  ASSERT_TRUE(rc.has_value()) << "tau-controller did not exit after SIGTERM";
  EXPECT_EQ(*rc, 0);
  const StopShape s = stop_shape(cruise, stop);
  EXPECT_GT(s.cruise_step, 0.0) << s.around;
  EXPECT_EQ(s.first_other_controlword, 0x0007U) << "Disable operation, once at rest" << s.around;
  EXPECT_GE(s.slowing_steps, 3) << "no ramp on the path before the power went" << s.around;
  EXPECT_LT(s.last_step, 0.2 * s.cruise_step) << "power removed before the arm was at rest";
}

// An overrun burst (`overrun_burst`, at its default 32 of the last 64 cycles late), made as a
// starved host makes one: the test stops the controller's process (SIGSTOP) for 10 ms, lets it
// go on (SIGCONT) until it ran a cycle (the drives saw its SYNC), and stops it again. Each stop
// makes a cycle late: the one that starts after it, its deadline long past (a cycle that was
// asleep through the stop wakes to its own deadline and is not late, but the one after it is,
// at once), so at least every other cycle of the train is late, and a burst follows within 64
// of them. A guest's loop makes at most 18 of 64 late by itself (QEMU/TCG beside a busy core).
// The test's threads and the controller share one CPU, the train's above the rest (SCHED_FIFO
// 40): a train thread delayed on another virtual CPU would let the loop run on unstopped.
class OverrunBurstCellE2E : public CellE2E {
 protected:
  void SetUp() override {
    ASSERT_EQ(::sched_getaffinity(0, sizeof cpus_, &cpus_), 0);
    cpu_set_t one;
    CPU_ZERO(&one);
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
      if (CPU_ISSET(cpu, &cpus_)) {
        CPU_SET(cpu, &one);
        break;
      }
    }
    // This thread's: the drives', DDS's and the controller's threads, made after, inherit it.
    ASSERT_EQ(::sched_setaffinity(0, sizeof one, &one), 0);
    overrun_burst_ = tau::loop::ControllerConfig{}.overrun_burst;
    start("");
  }
  void TearDown() override {
    CellE2E::TearDown();
    ::sched_setaffinity(0, sizeof cpus_, &cpus_);
  }

  // Starves the controller in the background for `cycles` cycles or until it is destroyed;
  // it always leaves the controller running.
  class Starver {
   public:
    Starver(OverrunBurstCellE2E& test, int cycles)
        : thread_([this, &test, cycles] {
            if (test.fifo_) {
              sched_param param{};
              param.sched_priority = 40;
              ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &param);
            }
            for (int i = 0; i < cycles && !done_.load(); ++i) {
              test.controller_->signal(SIGSTOP);
              std::this_thread::sleep_for(std::chrono::milliseconds(10));
              const std::uint64_t syncs = test.drives_->snapshot(1).sync_count;
              test.controller_->signal(SIGCONT);
              // Polled every 2 ms, within the 4 ms period: in UML every poll is a few system
              // calls of a few hundred microseconds each beside a busy host, and polled at
              // 100 us this thread alone took the guest's CPU from the loop (no SYNC for
              // seconds, the drives' heartbeat consumers timed out).
              const auto give_up = Clock::now() + std::chrono::seconds(1);
              while (test.drives_->snapshot(1).sync_count == syncs && Clock::now() < give_up) {
                std::this_thread::sleep_for(std::chrono::milliseconds(2));
              }
            }
            test.controller_->signal(SIGCONT);
          }) {}
    Starver(const Starver&) = delete;
    Starver& operator=(const Starver&) = delete;
    ~Starver() {
      done_ = true;
      thread_.join();
    }

   private:
    std::atomic<bool> done_{false};
    std::thread thread_;
  };

  cpu_set_t cpus_{};
};

TEST_F(OverrunBurstCellE2E, AnOverrunBurstIsACategory1StopOnThePath) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.3);
  const std::int64_t stop = monotonic_ns();
  std::optional<tau_msg_RobotState> disabled;
  {
    // 64 cycles make the burst; the stop's ramp (50 periods at the most) goes on starved.
    const Starver starver(*this, 150);
    disabled = wait_mode(tau_msg_MODE_DISABLED, 60000);
  }
  ASSERT_TRUE(disabled.has_value()) << "no stop after the overrun burst";
  EXPECT_EQ(disabled->stop_category, 1);
  EXPECT_EQ(disabled->fault_code, 0U) << disabled->fault_text;
  bool named = false;
  while (auto e = cell_->next_event(500)) {
    if (e->kind != tau_msg_EVENT_STOP) continue;
    EXPECT_EQ(e->stop_category, 1) << e->text;
    named = named || std::string(e->text).find("overrun burst") != std::string::npos;
  }
  EXPECT_TRUE(named) << "no EVENT_STOP naming the overrun burst";
  const StopShape s = stop_shape(cruise, stop);
  EXPECT_GT(s.cruise_step, 0.0) << s.around;
  EXPECT_EQ(s.first_other_controlword, 0x0007U) << "Disable operation, once at rest" << s.around;
  EXPECT_GE(s.slowing_steps, 3) << "no ramp on the path before the power went" << s.around;
  EXPECT_LT(s.last_step, 0.2 * s.cruise_step) << "power removed before the arm was at rest";
}

// Issue 11, defect 5: SIGTERM during a slow move ends with the robot stopped (configured stop
// deceleration), the drives disabled, the final DISABLED state published and no reply to the
// controller's own DISABLE.
TEST_F(CellE2E, SigtermDuringASlowMoveStopsDisablesAndPublishesTheFinalState) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const auto r = command(tau_msg_COMMAND_MOVE_TO, 1.35, 0.35, 0.0, 0.02, 0.01);
  ASSERT_TRUE(r.accepted) << r.reason;
  ASSERT_TRUE(wait_mode(tau_msg_MODE_MOVING, 20000).has_value()) << "the move did not start";
  controller_->signal(SIGTERM);
  std::optional<tau_msg_RobotState> last;
  std::optional<int> rc;
  const auto deadline = Clock::now() + std::chrono::seconds(15);
  while (!rc && Clock::now() < deadline) {
    cell_->heartbeat();
    if (auto st = cell_->next_state(50)) last = st;
    rc = controller_->wait_exit(1);
  }
  ASSERT_TRUE(rc.has_value()) << "tau-controller did not exit after SIGTERM";
  EXPECT_EQ(*rc, 0);
  while (auto st = cell_->next_state(200)) last = st;
  ASSERT_TRUE(last.has_value());
  EXPECT_EQ(last->mode, tau_msg_MODE_DISABLED) << "the last state published is not DISABLED";
  EXPECT_EQ(last->stop_category, 1) << "[stops] shutdown: category 1";
  for (std::uint8_t node = 1; node <= 3; ++node) {
    const auto snap = drives_->snapshot(node);
    EXPECT_NE(snap.power, tau::cia402::PowerState::kOperationEnabled) << "node " << int(node);
  }
  EXPECT_FALSE(cell_->next_reply(200).has_value()) << "a reply to the controller's own DISABLE";
  // Released, not abandoned: pre-operational, and no drive faults when the master's heartbeat
  // stops (its consumer time here is 3 s; an absence is watched for 5 s).
  std::array<std::uint64_t, 3> emcys{};
  for (std::uint8_t node = 1; node <= 3; ++node) {
    const auto snap = drives_->snapshot(node);
    EXPECT_EQ(snap.nmt, tau::canopen::NmtState::kPreOperational) << "node " << int(node);
    emcys[node - 1] = snap.counters.emcys_sent;
  }
  std::this_thread::sleep_for(std::chrono::seconds(5));
  for (std::uint8_t node = 1; node <= 3; ++node) {
    const auto snap = drives_->snapshot(node);
    EXPECT_EQ(snap.counters.emcys_sent, emcys[node - 1])
        << "node " << int(node) << " sent an EMCY (0x" << std::hex << snap.error_code
        << ") after the controller had gone";
    EXPECT_NE(snap.power, tau::cia402::PowerState::kFault) << "node " << int(node);
  }
}

// A cell that goes quiet mid-move (killed, or its network gone): the robot stops within the
// link timeout and says why.
// The stop is the link_lost row's, category 2 (as node 1 saw it): cruising on until the link
// timeout, then a ramp on the path with Enable operation kept, at rest.
TEST_F(CellE2E, ACellThatGoesQuietMidMoveStopsTheRobot) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const std::int64_t cruise = cruise_to(0.35);
  const std::int64_t quiet = monotonic_ns();
  const auto quiet_from = Clock::now();
  // No heartbeat from here on: just read the state.
  std::optional<tau_msg_RobotState> s;
  while (Clock::now() - quiet_from < std::chrono::seconds(20)) {
    s = cell_->next_state(100);
    if (s && s->mode == tau_msg_MODE_HOLDING) break;
  }
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->mode, tau_msg_MODE_HOLDING) << "the robot went on moving without its cell";
  EXPECT_GT(std::abs(s->tcp_command_m[1] - 0.35), 0.05) << "it finished the move instead";
  EXPECT_EQ(s->stop_category, 2) << "[stops] link_lost: category 2 by default";
  bool link_lost = false;
  while (auto e = cell_->next_event(500)) {
    if (e->kind != tau_msg_EVENT_LINK_LOST) continue;
    link_lost = true;
    EXPECT_EQ(e->stop_category, 2);
  }
  EXPECT_TRUE(link_lost) << "no LINK_LOST event";
  ASSERT_TRUE(wait_settled(20000));
  const StopShape shape = stop_shape(cruise, quiet);
  EXPECT_GT(shape.cruise_step, 0.0) << shape.around;
  EXPECT_EQ(shape.first_other_controlword, 0x000FU)
      << "power kept: Enable operation" << shape.around;
  EXPECT_GE(shape.slowing_steps, 3) << "no ramp on the path" << shape.around;
  EXPECT_EQ(shape.last_step, 0.0) << "not at rest";
}

// The cell controller is a real tau-cell process, SIGKILLed in the middle of `move --wait`: the
// robot stops within the link timeout (1 s) instead of finishing the move.
TEST_F(CellE2E, ACellControllerKilledMidMoveStopsTheRobot) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  ControllerProcess cell({"--prefix", prefix(), "--timeout", "120", "move", "1.35", "0.35", "0",
                          "--speed", "0.05", "--wait"},
                         TAU_CELL_BIN);
  ASSERT_TRUE(cell.started());
  std::optional<tau_msg_RobotState> s;
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < deadline) {
    s = cell_->next_state(100);  // this test's own client stays silent: it moves nothing
    if (s && s->mode == tau_msg_MODE_MOVING) break;
  }
  ASSERT_TRUE(s && s->mode == tau_msg_MODE_MOVING) << "tau-cell's move did not start";
  cell.signal(SIGKILL);
  ASSERT_TRUE(cell.wait_exit(5000).has_value());
  while (Clock::now() < deadline + std::chrono::seconds(20)) {
    s = cell_->next_state(100);
    if (s && s->mode == tau_msg_MODE_HOLDING) break;
  }
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->mode, tau_msg_MODE_HOLDING);
  EXPECT_GT(0.35 - s->tcp_command_m[1], 0.1) << "the robot finished the killed cell's move";
}

// tau-cell's jog and stream against the real controller and drives.
TEST_F(CellE2E, TauCellJogsAndStreamsAPath) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const auto before = cell_->next_state(2000);
  ASSERT_TRUE(before.has_value());
  ControllerProcess jog({"--prefix", prefix(), "--timeout", "60", "jog", "0", "0.05", "0",
                         "--for", "1", "--wait"},
                        TAU_CELL_BIN);
  ASSERT_TRUE(jog.started());
  const auto jog_rc = jog.wait_exit(90000);
  ASSERT_TRUE(jog_rc.has_value());
  EXPECT_EQ(*jog_rc, 0);
  auto after = wait_mode(tau_msg_MODE_HOLDING, 20000);
  ASSERT_TRUE(after.has_value());
  // 0.05 m/s for 1 s is at most 5 cm (+ the 0.2 s timeout); a starved guest runs fewer loop
  // cycles and the jog then moves less (path time is per cycle): direction and bound only here,
  // the distance is checked in tests/loop.
  const double moved = after->tcp_command_m[1] - before->tcp_command_m[1];
  EXPECT_GT(moved, 0.001) << "the jog did not move the TCP along +y";
  EXPECT_LT(moved, 0.05 * 1.2 + 0.01);
  EXPECT_NEAR(after->tcp_command_m[0], before->tcp_command_m[0], 1e-9);
  EXPECT_NEAR(after->tcp_command_m[2], before->tcp_command_m[2], 1e-9);
  // A quarter of a 2 cm circle at 50 Hz in 2 s, at rest at both ends, from wherever the TCP
  // is (--from-here). 50 Hz: the controller's 64-point buffer then spans 1.28 s, so with the
  // 0.5 s stream delay above a starved guest's stalls of either side (up to ~0.5 s) fit.
  const std::string csv = config_path_ + ".csv";
  {
    std::ofstream out(csv);
    out << "t,x,y,z\n";
    for (int k = 0; k <= 100; ++k) {
      const double t = 0.02 * k;
      const double pi = 3.14159265358979;
      const double phase = pi / 2.0 * (t / 2.0 - std::sin(pi * t) / (2.0 * pi));
      out << t << "," << 1.33 + 0.02 * std::cos(phase) << "," << 0.02 * std::sin(phase) << ",0\n";
    }
  }
  ControllerProcess stream({"--prefix", prefix(), "--timeout", "60", "stream", csv,
                            "--from-here"},
                           TAU_CELL_BIN);
  ASSERT_TRUE(stream.started());
  const auto stream_rc = stream.wait_exit(90000);
  std::remove(csv.c_str());
  ASSERT_TRUE(stream_rc.has_value());
  EXPECT_EQ(*stream_rc, 0);
  EXPECT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
}

// Command -> reply and command -> first setpoint of the move at the drive, over DDS loopback
// and vcan. Printed, not asserted (timing is not a test here; the guest is not real time).
TEST_F(CellE2E, CommandLatencies) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  std::vector<double> reply_us;
  std::vector<double> setpoint_us;
  for (int i = 0; i < 20; ++i) {
    const double y = (i % 2 == 0) ? 0.05 : -0.05;
    const auto before = drives_->targets(1).size();
    const auto t0 = Clock::now();
    const std::int64_t t0_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                   t0.time_since_epoch()).count();
    const auto r = command(tau_msg_COMMAND_MOVE_TO, 1.35, y, 0.0, 0.5);
    const auto t1 = Clock::now();
    ASSERT_TRUE(r.accepted) << r.reason;
    reply_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
    const auto targets = drives_->targets(1);
    const std::int32_t held = before > 0 ? targets[before - 1].target_counts : 0;
    for (std::size_t k = before; k < targets.size(); ++k) {
      if (targets[k].target_counts != held && targets[k].rx_time_ns > t0_ns) {
        setpoint_us.push_back(static_cast<double>(targets[k].rx_time_ns - t0_ns) * 1e-3);
        break;
      }
    }
  }
  ASSERT_EQ(setpoint_us.size(), reply_us.size());
  const auto pct = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
  };
  std::printf("command -> reply: median %.0f us, p95 %.0f us; command -> first setpoint at the "
              "drive: median %.0f us, p95 %.0f us (20 moves, 250 Hz loop)\n",
              pct(reply_us, 0.5), pct(reply_us, 0.95), pct(setpoint_us, 0.5),
              pct(setpoint_us, 0.95));
}

TEST_F(CellE2E, ControllerRefusesABadConfigurationClearly) {
  const std::string bad = config_path_ + ".bad";
  std::ofstream(bad) << "[loop]\nrate_hz = 5000\n";
  ControllerProcess p({"-c", bad, "--check"});
  ASSERT_TRUE(p.started());
  const auto rc = p.wait_exit(10000);
  std::remove(bad.c_str());
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 1);
}

// Homing (issue 28 item 5): arms mounted off their design zero read outside the joint limits,
// ENABLE is refused with the joints; `tau-cell zero` at the home pose writes the offsets into the
// controller's file; the controller restarted with it enables and reads the home pose.
class ZeroOffsetCellE2E : public CellE2E {
 protected:
  void SetUp() override {}
};

TEST_F(ZeroOffsetCellE2E, AWrongOffsetIsRefusedAtEnableAndTauCellZeroWritesTheRightOnes) {
  const std::vector<std::int32_t> counts = {1'000'000, 7'000'000, -2'000'000};
  start("", "", counts);
  // Once the drives' positions are in the state (an ENABLE before would be checked while
  // enabling, a fault without power: tests/loop).
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  bool known = false;
  while (!known && Clock::now() < deadline) {
    const auto s = cell_->next_state(100);
    known = s && std::abs(s->joint_actual_rad[1] - counts[1] / kCountsPerRad) < 1e-6 &&
            s->drive_state[0] != 0 && s->drive_state[1] != 0 && s->drive_state[2] != 0;
  }
  ASSERT_TRUE(known) << "the drives' positions never reached the state";
  const auto refused = command(tau_msg_COMMAND_ENABLE);
  EXPECT_FALSE(refused.accepted);
  char joints[64];
  std::snprintf(joints, sizeof joints, " (joints %.1f, %.1f, %.1f deg)",
                counts[0] / kCountsPerRad * 180 / M_PI, counts[1] / kCountsPerRad * 180 / M_PI,
                counts[2] / kCountsPerRad * 180 / M_PI);
  EXPECT_EQ(std::string(refused.reason),
            std::string("actual joints outside the joint limits: check [drives] "
                        "zero_offset_counts") +
                joints);
  const auto still = cell_->next_state(5000);
  ASSERT_TRUE(still.has_value());
  EXPECT_EQ(still->mode, tau_msg_MODE_DISABLED);

  ControllerProcess zero({"--prefix", prefix(), "--timeout", "60", "zero", config_path_},
                         TAU_CELL_BIN);
  ASSERT_TRUE(zero.started());
  const auto rc = zero.wait_exit(90000);
  ASSERT_TRUE(rc.has_value());
  ASSERT_EQ(*rc, 0);
  std::ifstream in(config_path_);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("[drives]\nzero_offset_counts = [ 1000000, 7000000, -2000000 ]\n"
                      "feedback_max_missed_syncs = 10\n"),
            std::string::npos)
      << text;

  // The controller restarted with the file (SIGTERM: the drives are left disabled, quiet).
  controller_->signal(SIGTERM);
  ASSERT_TRUE(controller_->wait_exit(30000).has_value());
  cell_.reset();
  controller_ = std::make_unique<ControllerProcess>(std::vector<std::string>{"-c", config_path_});
  ASSERT_TRUE(controller_->started());
  tau::dds::BridgeConfig bc;
  bc.topic_prefix = prefix();
  cell_ = std::make_unique<tau::cell::CellEndpoint>(bc);
  ASSERT_TRUE(cell_->wait_for_robot(30000)) << "the controller did not come up again";
  const auto accepted = command(tau_msg_COMMAND_ENABLE);
  EXPECT_TRUE(accepted.accepted) << accepted.reason;
  const auto holding = wait_mode(tau_msg_MODE_HOLDING, 20000);
  ASSERT_TRUE(holding.has_value());
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(holding->joint_actual_rad[i], 0.0, 1.0 / kCountsPerRad);
}

// A calibrated robot: the controller runs the real robot's geometry (all 63 parameters in
// error, σ = 0.5 mm / 0.5 mrad) with its compensation table, both files as `tau-calib identify`
// and `tau-calib table` would write them. The drives' final positions must put the *real*
// robot's TCP on the goal, which the nominal IK misses by millimetres.
class CompensatedCellE2E : public CellE2E {
 protected:
  void SetUp() override {
    real_ = tau::kin::reference_geometry();
    tau::calib::randomize_errors(real_, 0.5e-3, 0.5e-3, 2);
    const std::string stem = "/tmp/tau-e2e-" + std::to_string(::getpid());
    geometry_path_ = stem + "-geometry.toml";
    table_path_ = stem + "-table.bin";
    tau::kin::save_geometry(real_, geometry_path_, "e2e: tau-ref-1 with random errors, seed 2");
    tau::comp::build_table(real_).save(table_path_);
    start("[robot]\ngeometry = \"" + geometry_path_ + "\"\ntable = \"" + table_path_ + "\"\n");
  }
  void TearDown() override {
    CellE2E::TearDown();
    std::remove(geometry_path_.c_str());
    std::remove(table_path_.c_str());
  }

  tau::kin::Geometry real_;
  std::string geometry_path_;
  std::string table_path_;
};

TEST_F(CompensatedCellE2E, MovePutsTheRealRobotsTcpOnTheGoal) {
  ASSERT_TRUE(command(tau_msg_COMMAND_ENABLE).accepted);
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 20000).has_value());
  const tau::kin::Vec3 goal(1.32, -0.25, 0.12);
  const auto r = command(tau_msg_COMMAND_MOVE_TO, goal.x(), goal.y(), goal.z(), 0.3);
  ASSERT_TRUE(r.accepted) << r.reason;
  ASSERT_TRUE(wait_mode(tau_msg_MODE_HOLDING, 30000).has_value());
  ASSERT_TRUE(wait_settled(20000)) << "the drives did not reach their last targets";

  // Where the drives stand, through the real robot's full model (independent of the
  // controller's own state report).
  tau::kin::Vec3 theta;
  for (std::uint8_t node = 1; node <= 3; ++node) {
    theta[node - 1] = static_cast<double>(drives_->snapshot(node).position_actual_counts) /
                      kCountsPerRad;
  }
  const tau::kin::FullFkResult fk = tau::kin::full_fk(real_, theta);
  ASSERT_EQ(fk.status, tau::kin::Status::kOk);
  // Table 0.005 µm, rounding to counts up to 0.5 count per joint (~0.1 µm).
  EXPECT_LT((fk.tcp_m - goal).norm(), 0.5e-6) << "the real TCP misses the goal";

  // The exact full-model inverse agrees to a count; the nominal one is far off, so the
  // compensation really acted.
  tau::kin::Vec3 exact;
  ASSERT_EQ([&] { const auto solved = tau::kin::full_ik(real_, goal, {.start = tau::kin::IkStart::kTcpOffsetPose}); exact = solved.theta_rad; return solved.status; }(), tau::kin::Status::kOk);
  const auto nominal = tau::kin::nominal_ik(real_, goal);
  ASSERT_EQ(nominal.status, tau::kin::Status::kOk);
  double nominal_off_counts = 0.0;
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(theta[j] * kCountsPerRad, exact[j] * kCountsPerRad, 1.0) << "joint " << j + 1;
    nominal_off_counts =
        std::max(nominal_off_counts, std::fabs(nominal.theta_rad[j] - exact[j]) * kCountsPerRad);
  }
  EXPECT_GT(nominal_off_counts, 1000.0);
  const tau::kin::FullFkResult nominal_fk = tau::kin::full_fk(real_, nominal.theta_rad);
  ASSERT_EQ(nominal_fk.status, tau::kin::Status::kOk);
  EXPECT_GT((nominal_fk.tcp_m - goal).norm(), 100e-6);
  std::printf("real TCP off the goal: %.4f um compensated, %.1f um with the nominal IK\n",
              (fk.tcp_m - goal).norm() * 1e6, (nominal_fk.tcp_m - goal).norm() * 1e6);

  // The controller's own report (its full model over the drives' positions) says the same.
  std::optional<tau_msg_RobotState> s;
  for (int i = 0; i < 3; ++i) s = cell_->next_state(2000);
  ASSERT_TRUE(s.has_value());
  const tau::kin::Vec3 reported(s->tcp_actual_m[0], s->tcp_actual_m[1], s->tcp_actual_m[2]);
  EXPECT_LT((reported - goal).norm(), 0.5e-6);
}

}  // namespace
