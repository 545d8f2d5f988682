// CanopenDriveBus (the loop's DriveBus over the master) against in-process simulated drives:
// radians pass through to the master, which alone applies the axis scale; the loop's request
// is forwarded every cycle without undoing the master's quick stop on a fault; the loop's
// time is what the master sees; no allocation per cycle.
#include "tau/service/canopen_bus.hpp"

#include <gtest/gtest.h>

#include <memory>

#include "support/alloc_counter.hpp"
#include "support/sim_bus.hpp"

namespace {

using namespace tau::canopen;
using tau::loop::DriveFeedback;
using tau::loop::DriveRequest;
using tau::test::SimBus;
using P = tau::cia402::PowerState;
constexpr std::int64_t kMs = 1'000'000;

class CanopenDriveBusTest : public ::testing::Test {
 protected:
  void SetUp() override {
    MasterConfig c;
    for (std::uint8_t n = 1; n <= 3; ++n) {
      DriveConfig d;
      d.node_id = n;
      d.scale.counts_per_rad = 1e7 + 1e6 * n;  // a different scale per axis
      d.scale.zero_offset_counts = 1000 * n;
      c.drives.push_back(d);
      bus_.drives.emplace_back(n, 1000 * n);  // at theta = 0
    }
    c.boot_timeout_ms = 200;
    c.sdo_timeout_ms = 20;
    master_ = std::make_unique<Master>(c, bus_);
    master_->start();
    sut_ = std::make_unique<tau::service::CanopenDriveBus>(*master_, tau::service::CanopenDriveBus::Config{});
  }

  // One loop cycle: read, then write `request_`.
  void step(int n = 1) {
    for (int i = 0; i < n; ++i) {
      now_ += kMs;
      bus_.tick(now_);
      sut_->read_feedback(now_, feedback_);
      sut_->write_request(now_, request_);
    }
  }

  void enable() {
    request_.enable = true;
    for (int i = 0; i < 30 && !feedback_.enabled; ++i) step();
    ASSERT_TRUE(feedback_.enabled);
  }

  SimBus bus_;
  std::unique_ptr<Master> master_;
  std::unique_ptr<tau::service::CanopenDriveBus> sut_;
  DriveRequest request_{};
  DriveFeedback feedback_{};
  std::int64_t now_ = 1'000 * kMs;
};

TEST_F(CanopenDriveBusTest, RadiansAreScaledOnceByTheMaster) {
  step(2);
  enable();
  request_.theta_rad = {0.001, -0.002, 0.0005};
  step(3);
  const auto& config = master_->config();
  for (std::size_t i = 0; i < 3; ++i) {
    const std::int32_t counts = to_counts(request_.theta_rad[i], config.drives[i].scale);
    EXPECT_EQ(sut_->states().drives[i].target_sent_counts, counts) << i;
    EXPECT_EQ(bus_.drives[i].position(), counts) << i;
    EXPECT_NEAR(feedback_.theta_rad[i], request_.theta_rad[i], 1.0 / config.drives[i].scale.counts_per_rad);
  }
}

TEST_F(CanopenDriveBusTest, LoopStillAskingForEnableDoesNotUndoTheMastersQuickStop) {
  step(2);
  enable();
  bus_.drives[1].fault(0x2310, bus_.rx());
  step(5);  // the loop has not reacted: it still asks for enable
  EXPECT_TRUE(feedback_.fault);
  EXPECT_EQ(sut_->states().drives[0].request, Request::kQuickStop);
  EXPECT_EQ(bus_.drives[0].power(), P::kQuickStopActive);
  EXPECT_EQ(bus_.drives[2].power(), P::kQuickStopActive);
  // The loop's fault handling: disable, then a fault reset; enable once it is clear.
  request_.enable = false;
  step(1);
  request_.fault_reset = true;
  for (int i = 0; i < 20 && feedback_.fault; ++i) step();
  EXPECT_FALSE(feedback_.fault);
  request_.fault_reset = false;
  enable();
}

TEST_F(CanopenDriveBusTest, CyclesDoNotAllocate) {
  step(2);
  enable();
  bus_.record = false;
  for (auto& d : bus_.drives) d.log = false;
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    request_.theta_rad[0] += 1e-6;
    step();
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(feedback_.enabled);
}

}  // namespace
