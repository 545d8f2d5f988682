// The real CANopen master against the fake CiA 402 drives (the code tau-fake-drive runs) on the
// in-memory bus ("mem:NAME"), natively: no VM, no kernel CAN. Start-up (identity check, SDO
// configuration, NMT), enable, a move, disable, and no allocation per cycle on the mem channel.
// The drives run in their own thread, as in tau-controller; the master is cycled from the test
// thread. The vcan path keeps its own tests (master_fake_test.cpp).
#include <gtest/gtest.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "tau/canopen/master.hpp"
#include "tau/canopen/mem_bus.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/fake/runner.hpp"

namespace {

using namespace tau::canopen;
using P = tau::cia402::PowerState;
constexpr std::int64_t kMs = 1'000'000;
// 10 ms: natively this is plenty; the test machine is shared and the tsan preset runs this too.
constexpr std::int64_t kPeriodNs = 10 * kMs;
constexpr std::int32_t kStartCounts = 250'000;

std::int64_t now_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void sleep_until(std::int64_t t_ns) {
  const timespec ts{static_cast<time_t>(t_ns / 1'000'000'000),
                    static_cast<long>(t_ns % 1'000'000'000)};
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

MasterConfig master_config() {
  MasterConfig c;
  c.cycle_period_ns = kPeriodNs;
  for (std::uint8_t n = 1; n <= 3; ++n) {
    DriveConfig d;
    d.node_id = n;
    d.vendor_id = 0x00000A1D;  // the fake's identity: 0x1018:1 and :2 are checked
    d.product_code = 0x00000402;
    d.heartbeat_producer_ms = 50;
    d.heartbeat_timeout_ms = 1000;
    d.following_error_window_counts = 100'000;
    d.following_error_timeout_ms = 50;
    d.tpdo2_every_n_syncs = 5;
    c.drives.push_back(d);
  }
  c.master_heartbeat_ms = 50;
  c.drive_consumer_timeout_ms = 2000;
  // A shared machine (and ThreadSanitizer) may pause a thread for tens of ms: timing is the
  // benchmark's subject, not this test's.
  c.drive_sync_supervision = false;
  c.sdo_timeout_ms = 500;
  c.boot_timeout_ms = 3000;
  c.tpdo_timeout_cycles = 20;
  return c;
}

/// Three fake drives on one in-memory bus and the master on its other end.
class MemRig {
 public:
  explicit MemRig(MasterConfig config = master_config())
      : config_(std::move(config)),
        bus_(std::make_shared<MemBus>("test")),
        fake_(bus_, {1, 2, 3}, fake_options()),
        channel_(bus_),
        master_(config_, channel_) {
    fake_.start();
  }
  ~MemRig() { fake_.stop(); }
  MemRig(const MemRig&) = delete;
  MemRig& operator=(const MemRig&) = delete;

  Master& master() { return master_; }
  tau::fake::DriveRunner& fake() { return fake_; }
  MemChannel& channel() { return channel_; }
  const DriveStates& out() const { return out_; }
  std::array<std::int32_t, kMaxDrives> targets{};

  void start() {
    master_.start();
    next_ = now_ns();
  }
  void cycle() {
    next_ += kPeriodNs;
    next_ = std::max(next_, now_ns());  // re-phase after a pause
    sleep_until(next_);
    for (std::size_t i = 0; i < 3; ++i) {
      if (!out_.drives[i].operation_enabled) targets[i] = out_.drives[i].position_actual_counts;
    }
    std::array<double, kMaxDrives> rad{};
    for (std::size_t i = 0; i < 3; ++i) rad[i] = to_rad(targets[i], config_.drives[i].scale);
    master_.cycle(rad, now_ns(), out_);
  }
  bool run_until(const std::function<bool(const DriveStates&)>& done, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i) {
      cycle();
      if (done(out_)) return true;
    }
    return false;
  }

 private:
  static tau::fake::RunnerOptions fake_options() {
    tau::fake::RunnerOptions o;
    o.drive.initial_position_counts = kStartCounts;
    return o;
  }
  MasterConfig config_;
  std::shared_ptr<MemBus> bus_;
  tau::fake::DriveRunner fake_;
  MemChannel channel_;
  Master master_;
  DriveStates out_{};
  std::int64_t next_ = 0;
};

std::string faults(const DriveStates& s) {
  std::string text;
  for (std::size_t i = 0; i < s.count; ++i) {
    char b[160];
    describe_faults(s.drives[i].faults, b, sizeof b);
    text += "[node " + std::to_string(s.drives[i].node_id) + ": " +
            std::string(tau::cia402::to_string(s.drives[i].power)) + ", {" + b + "}] ";
  }
  return text;
}

TEST(MasterOnMemBus, TheRunnerNamesItsBus) {
  auto bus = std::make_shared<MemBus>("cell");
  tau::fake::DriveRunner sut(bus, {1, 2, 3});
  EXPECT_EQ(sut.interface_name(), "mem:cell");
  EXPECT_THROW(tau::fake::DriveRunner(std::shared_ptr<MemBus>{}, {1}), std::invalid_argument);
}

TEST(MasterOnMemBus, StartUpChecksIdentityConfiguresBySdoAndGoesOperational) {
  MemRig rig;
  rig.start();
  for (std::size_t i = 0; i < 3; ++i) {
    Master& m = rig.master();
    EXPECT_EQ(m.sdo_read(i, od::kDeviceType, 0), od::kDeviceTypeCia402Servo);
    EXPECT_EQ(m.sdo_read(i, od::kModesOfOperation, 0), 8U);
    EXPECT_EQ(m.sdo_read(i, od::kInterpolationTimePeriod, 1), 10U);
    EXPECT_EQ(m.sdo_read(i, od::kProducerHeartbeatTime, 0), 50U);
    EXPECT_EQ(m.sdo_read(i, od::kTpdo1Communication, 1), 0x40000181U + i);
    EXPECT_EQ(m.sdo_read(i, od::kRpdo1Mapping, 2), 0x607A0020U);
    EXPECT_FALSE(m.device_info(i).name.empty());  // a segmented upload over the rings
  }
  ASSERT_TRUE(rig.run_until(
      [](const DriveStates& s) {
        return std::all_of(s.drives.begin(), s.drives.begin() + 3, [](const DriveState& d) {
          return d.nmt == NmtState::kOperational && d.heartbeat_seen && d.tpdo2_valid;
        });
      },
      300))
      << faults(rig.out());
  for (std::uint8_t n = 1; n <= 3; ++n)
    EXPECT_EQ(rig.fake().snapshot(n).nmt, NmtState::kOperational);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(rig.out().drives[i].position_actual_counts, kStartCounts);
    EXPECT_EQ(rig.out().drives[i].faults, 0U) << faults(rig.out());
  }
  EXPECT_EQ(rig.out().bus.tx_dropped, 0U);
}

TEST(MasterOnMemBus, StartUpRefusesAnotherProduct) {
  MasterConfig c = master_config();
  c.drives[1].product_code = 0x00000999;
  MemRig rig(c);
  try {
    rig.master().start();
    ADD_FAILURE() << "start() must refuse node 2";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("drive node 2: SDO read 0x1018:02: read back 0x00000402"),
              std::string::npos)
        << e.what();
  }
}

TEST(MasterOnMemBus, EnableMoveAndDisable) {
  MemRig rig;
  rig.start();
  rig.master().enable_all();
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return s.all_enabled; }, 300))
      << faults(rig.out());
  for (std::uint8_t n = 1; n <= 3; ++n)
    EXPECT_EQ(rig.fake().snapshot(n).power, P::kOperationEnabled);

  // A cosine ramp of 100000 counts over 40 cycles, then hold until the drives are there.
  const std::array<std::int32_t, 3> goal{kStartCounts + 100'000, kStartCounts - 100'000,
                                         kStartCounts + 50'000};
  for (int k = 1; k <= 40; ++k) {
    const double s = 0.5 * (1.0 - std::cos(std::numbers::pi * k / 40.0));
    for (std::size_t i = 0; i < 3; ++i) {
      rig.targets[i] =
          kStartCounts + static_cast<std::int32_t>(std::lround(s * (goal[i] - kStartCounts)));
    }
    rig.cycle();
    ASSERT_TRUE(rig.out().all_enabled) << faults(rig.out());
  }
  const bool arrived = rig.run_until(
      [&](const DriveStates& s) {
        for (std::size_t i = 0; i < 3; ++i) {
          if (std::abs(s.drives[i].position_actual_counts - goal[i]) > 50) return false;
        }
        return true;
      },
      300);
  ASSERT_TRUE(arrived) << "drive 1 at " << rig.out().drives[0].position_actual_counts << "; "
                       << faults(rig.out());
  EXPECT_FALSE(rig.out().any_fault) << faults(rig.out());
  EXPECT_EQ(rig.fake().snapshot(1).latched_target_counts, goal[0]);

  rig.master().disable_all();
  ASSERT_TRUE(rig.run_until(
      [](const DriveStates& s) {
        return std::none_of(s.drives.begin(), s.drives.begin() + 3,
                            [](const DriveState& d) { return d.operation_enabled; });
      },
      300))
      << faults(rig.out());
  for (std::uint8_t n = 1; n <= 3; ++n)
    EXPECT_NE(rig.fake().snapshot(n).power, P::kOperationEnabled);
  EXPECT_FALSE(rig.out().any_fault) << faults(rig.out());
  EXPECT_EQ(rig.out().bus.tx_dropped, 0U);
  EXPECT_EQ(rig.out().bus.tx_frames, rig.channel().stats().tx_frames);
}

TEST(MasterOnMemBus, CyclesOnTheMemChannelDoNotAllocate) {
  MemRig rig;
  rig.start();
  rig.master().enable_all();
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return s.all_enabled; }, 300))
      << faults(rig.out());
  std::size_t allocations = 0;
  {
    tau::test::AllocationCounter counter;  // this thread: the master's send and receive
    for (int i = 0; i < 50; ++i) {
      rig.targets[0] += 100;
      rig.cycle();
    }
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0U);
  EXPECT_TRUE(rig.out().all_enabled) << faults(rig.out());
}

}  // namespace
