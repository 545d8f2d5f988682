// Safe torque off end to end on a real vcan interface (through tools/vcan-run): the loop
// (tau::loop::Controller) over the CANopen master (CanopenDriveBus) against the fake CiA 402
// drives, STO switched through the fake's control socket as an operator's script does it.
// Start-up with all three drives in STO (as after an emergency stop) configures and comes up
// disabled, reporting STO; ENABLE is refused naming the drive; released, ENABLE works; STO while
// enabled is the STO fault with power removed at once (the controlwords show disable voltage,
// no quick-stop ramp); released, FAULT_RESET and ENABLE work again. Every wait is on a
// condition, bounded in cycles.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "tau/can/socketcan.hpp"
#include "tau/canopen/channel.hpp"
#include "tau/canopen/master.hpp"
#include "tau/fake/drive.hpp"
#include "support/vcan_rig.hpp"
#include "tau/fake/runner.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/loop/controller.hpp"
#include "tau/service/canopen_bus.hpp"

namespace {

using namespace tau::canopen;
using P = tau::cia402::PowerState;
using tau::loop::CommandKind;
using tau::loop::Mode;
constexpr std::int64_t kMs = 1'000'000;
// 20 ms, as the master's vcan test: User-Mode Linux on a shared machine.
constexpr std::int64_t kPeriodNs = 20 * kMs;
constexpr int kMaxWaitCycles = 500;  // 10 s at 20 ms: generous for QEMU/TCG
constexpr double kCountsPerRad = 64.0 * 1048576.0 / (2.0 * 3.141592653589793);

std::string iface() { return tau::test::vcan_interface(); }
std::int64_t now_ns() { return tau::test::monotonic_now_ns(); }
void sleep_until(std::int64_t t_ns) { tau::test::sleep_until_ns(t_ns); }

std::string temp_path(const char* what) {
  return "/tmp/tau-sto-" + std::to_string(::getpid()) + "-" + what;
}

MasterConfig master_config() {
  MasterConfig c;
  c.cycle_period_ns = kPeriodNs;
  for (std::uint8_t n = 1; n <= 3; ++n) {
    DriveConfig d;
    d.node_id = n;
    d.scale.counts_per_rad = kCountsPerRad;
    d.heartbeat_producer_ms = 50;
    d.heartbeat_timeout_ms = 400;
    d.tpdo2_every_n_syncs = 5;
    d.sto_statusword_bit = static_cast<std::int8_t>(tau::fake::kStatuswordStoBit);
    c.drives.push_back(d);
  }
  c.master_heartbeat_ms = 50;
  c.drive_consumer_timeout_ms = 1000;
  c.drive_sync_supervision = false;  // pauses of a shared UML host are no fault here
  c.sdo_timeout_ms = 300;
  c.boot_timeout_ms = 3000;
  c.tpdo_timeout_cycles = 4;
  return c;
}

/// A client of the fake's control socket (unix datagram, replies to our bound address).
class ControlClient {
 public:
  explicit ControlClient(const std::string& server) : my_path_(temp_path("client")) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un me{};
    me.sun_family = AF_UNIX;
    std::snprintf(me.sun_path, sizeof me.sun_path, "%s", my_path_.c_str());
    ::unlink(my_path_.c_str());
    if (fd_ < 0 || ::bind(fd_, reinterpret_cast<sockaddr*>(&me), sizeof me) != 0) {
      ADD_FAILURE() << "control client: " << std::strerror(errno);
    }
    to_.sun_family = AF_UNIX;
    std::snprintf(to_.sun_path, sizeof to_.sun_path, "%s", server.c_str());
    timeval tv{5, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~ControlClient() {
    if (fd_ >= 0) ::close(fd_);
    ::unlink(my_path_.c_str());
  }
  ControlClient(const ControlClient&) = delete;
  ControlClient& operator=(const ControlClient&) = delete;

  std::string ask(const std::string& cmd) {
    if (::sendto(fd_, cmd.data(), cmd.size(), 0, reinterpret_cast<sockaddr*>(&to_), sizeof to_) !=
        static_cast<ssize_t>(cmd.size())) {
      return "(not sent)";
    }
    char buf[2048];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string("(no reply)");
  }

 private:
  int fd_ = -1;
  std::string my_path_;
  sockaddr_un to_{};
};

tau::loop::ControllerConfig loop_config() {
  tau::loop::ControllerConfig c;
  c.period_s = static_cast<double>(kPeriodNs) * 1e-9;
  c.enable_timeout_s = 10.0;
  c.fault_reset_timeout_s = 10.0;
  c.following_window_rad = 0.05;
  c.stream_delay_s = 0.1;
  return c;
}

/// The fake drives (control socket on), the master on vcan, the loop over it.
class StoVcan : public ::testing::Test {
 protected:
  void SetUp() override {
    tau::fake::RunnerOptions o;
    o.control_socket_path = temp_path("ctl");
    // The arms at a reachable pose (the loop's enable needs a forward solution).
    const tau::kin::IkResult home =
        tau::kin::nominal_ik(tau::kin::reference_geometry(), tau::kin::Vec3(1.35, 0.0, 0.0));
    ASSERT_EQ(home.status, tau::kin::Status::kOk);
    for (int i = 0; i < 3; ++i) {
      o.initial_positions_counts.push_back(
          static_cast<std::int32_t>(std::lround(home.theta_rad[i] * kCountsPerRad)));
    }
    fake_ =
        std::make_unique<tau::fake::DriveRunner>(iface(), std::vector<std::uint8_t>{1, 2, 3}, o);
    fake_->start();
    control_ = std::make_unique<ControlClient>(o.control_socket_path);
    channel_ = std::make_unique<EndpointChannel>(Master::endpoint_config(config_, iface()));
    master_ = std::make_unique<Master>(config_, *channel_);
    bus_ = std::make_unique<tau::service::CanopenDriveBus>(*master_,
                                                           tau::service::CanopenDriveBus::Config{});
    loop_ = std::make_unique<tau::loop::Controller>(tau::kin::reference_geometry(), nullptr,
                                                    loop_config());
  }
  void TearDown() override {
    if (master_) master_->disable_all();
    loop_.reset();
    bus_.reset();
    master_.reset();
    channel_.reset();
    control_.reset();
    if (fake_) fake_->stop();
  }

  void start() {
    master_->start();
    next_ = now_ns();
  }
  /// One loop cycle at the period (re-phased after a pause of the host).
  void cycle() {
    next_ += kPeriodNs;
    const std::int64_t now = now_ns();
    if (next_ < now) next_ = now;
    sleep_until(next_);
    loop_->step(next_, *bus_);
    record_controlwords();
    tau::loop::Event e;
    while (loop_->events().try_pop(e)) events_.push_back(e);
  }
  bool run_until(const std::function<bool()>& done, int max_cycles = kMaxWaitCycles) {
    for (int i = 0; i < max_cycles; ++i) {
      cycle();
      if (done()) return true;
    }
    return false;
  }
  const DriveStates& states() const { return bus_->states(); }
  bool all_sto() const {
    const DriveStates& s = states();
    return s.count == 3 && s.drives[0].sto && s.drives[1].sto && s.drives[2].sto;
  }
  bool none_sto() const {
    const DriveStates& s = states();
    return !s.drives[0].sto && !s.drives[1].sto && !s.drives[2].sto;
  }

  std::uint64_t send(CommandKind kind) {
    tau::loop::Command c;
    c.client_id = 7;
    c.seq = ++seq_;
    c.kind = kind;
    EXPECT_TRUE(loop_->commands().try_push(c));
    return c.seq;
  }
  /// Cycles until the reply to `seq` arrives.
  tau::loop::Reply reply_to(std::uint64_t seq) {
    tau::loop::Reply r{};
    bool got = false;
    run_until([&] {
      tau::loop::Reply x;
      while (loop_->replies().try_pop(x)) {
        if (x.seq == seq) {
          r = x;
          got = true;
        }
      }
      return got;
    });
    EXPECT_TRUE(got) << "no reply to command " << seq;
    return r;
  }
  ::testing::AssertionResult enable() {
    const tau::loop::Reply r = reply_to(send(CommandKind::kEnable));
    if (!r.accepted) return ::testing::AssertionFailure() << "ENABLE refused: " << r.reason;
    if (!run_until([&] { return loop_->mode() == Mode::kHolding; })) {
      return ::testing::AssertionFailure()
             << "not holding: mode " << tau::loop::to_string(loop_->mode());
    }
    return ::testing::AssertionSuccess();
  }
  std::string sto(int node, bool on) {
    return control_->ask("sto " + std::to_string(node) + (on ? " on" : " off"));
  }

  void record_controlwords() {
    for (std::size_t i = 0; i < 3; ++i)
      controlwords_[i].push_back(states().drives[i].controlword_sent);
  }

  MasterConfig config_ = master_config();
  std::unique_ptr<tau::fake::DriveRunner> fake_;
  std::unique_ptr<ControlClient> control_;
  std::unique_ptr<EndpointChannel> channel_;
  std::unique_ptr<Master> master_;
  std::unique_ptr<tau::service::CanopenDriveBus> bus_;
  std::unique_ptr<tau::loop::Controller> loop_;
  std::vector<tau::loop::Event> events_;
  std::array<std::vector<std::uint16_t>, 3> controlwords_;
  std::int64_t next_ = 0;
  std::uint64_t seq_ = 0;
};

TEST_F(StoVcan, StartUpInStoEnableRefusedReleasedEnabledStoWhileEnabledIsACategory0Stop) {
  // As after an emergency stop: every drive's STO is on before the controller starts.
  EXPECT_EQ(control_->ask("sto all on").rfind("ok", 0), 0U);
  ASSERT_TRUE(fake_->snapshot(1).sto && fake_->snapshot(2).sto && fake_->snapshot(3).sto);
  ASSERT_NO_THROW(start()) << "the configuration's statusword polls must pass a drive in STO";

  // Up, configured and disabled, reporting STO on every drive (Ready to switch on, no voltage).
  ASSERT_TRUE(run_until([&] { return all_sto(); })) << "STO not reported";
  EXPECT_EQ(loop_->mode(), Mode::kDisabled);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_TRUE(states().drives[i].configured);
    EXPECT_EQ(states().drives[i].faults, 0U) << "STO is not a drive fault";
  }

  // ENABLE refused, naming the drive and STO.
  tau::loop::Reply r = reply_to(send(CommandKind::kEnable));
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "drive 1: safe torque off (STO) is active");
  EXPECT_EQ(loop_->mode(), Mode::kDisabled);

  // Released on 1 and 2 only: still refused, now naming drive 3.
  EXPECT_EQ(sto(1, false).rfind("ok", 0), 0U);
  EXPECT_EQ(sto(2, false).rfind("ok", 0), 0U);
  ASSERT_TRUE(run_until([&] { return !states().drives[0].sto && !states().drives[1].sto; }));
  r = reply_to(send(CommandKind::kEnable));
  EXPECT_FALSE(r.accepted);
  EXPECT_STREQ(r.reason, "drive 3: safe torque off (STO) is active");

  // All released: ENABLE works, no restart.
  EXPECT_EQ(sto(3, false).rfind("ok", 0), 0U);
  ASSERT_TRUE(run_until([&] { return none_sto(); }));
  ASSERT_TRUE(enable());

  // STO on drive 2 while enabled: the STO fault, power removed from all drives at once.
  for (auto& c : controlwords_) c.clear();
  events_.clear();
  const std::int32_t at_sto = fake_->snapshot(2).position_actual_counts;
  EXPECT_EQ(sto(2, true).rfind("ok", 0), 0U);
  ASSERT_TRUE(run_until([&] { return loop_->mode() == Mode::kFault; }));
  bool named = false;
  for (const tau::loop::Event& e : events_) {
    if (e.kind != tau::loop::EventKind::kFault) continue;
    EXPECT_EQ(e.code, tau::loop::kFaultSafeTorqueOff);
    EXPECT_STREQ(e.text, "drive 2: safe torque off (STO) is active");
    named = true;
  }
  EXPECT_TRUE(named) << "no fault event";
  // The controlwords after Operation enabled: straight to disable voltage (0x0000), never a
  // quick stop (0x0002, a controlled ramp) nor disable operation (0x0007).
  ASSERT_TRUE(run_until([&] {
    return fake_->snapshot(1).power == P::kSwitchOnDisabled &&
           fake_->snapshot(3).power == P::kSwitchOnDisabled;
  })) << "the other drives were not disabled";
  for (std::size_t i = 0; i < 3; ++i) {
    bool left_enable = false;
    for (const std::uint16_t cw : controlwords_[i]) {
      if (cw == tau::cia402::kCmdEnableOperation && !left_enable) continue;
      left_enable = true;
      EXPECT_EQ(cw, tau::cia402::kCmdDisableVoltage)
          << "drive " << i + 1 << ": controlword 0x" << std::hex << cw;
    }
    EXPECT_TRUE(left_enable) << "drive " << i + 1 << " never left enable";
  }
  EXPECT_EQ(fake_->snapshot(2).position_actual_counts, at_sto) << "no torque: the axis stays";

  // Released: FAULT_RESET, then ENABLE, without restarting anything.
  EXPECT_EQ(sto(2, false).rfind("ok", 0), 0U);
  r = reply_to(send(CommandKind::kFaultReset));
  EXPECT_TRUE(r.accepted) << r.reason;
  ASSERT_TRUE(run_until([&] { return none_sto() && loop_->mode() == Mode::kDisabled; }));
  ASSERT_TRUE(enable());
}

}  // namespace
