// tau::service::LoopThread as the service runs it: the real-time thread steps the controller
// over ideal drives at 1 kHz while this thread does the middleware's part (commands into the
// ring, the counters, the diagnostics and fault-report rings, the setup failures). Every
// cross-thread access of the service is here, so the tsan preset (label `threads`) checks them.
// Waits on conditions with generous bounds, never on timing.
#include "tau/service/loop_thread.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "support/ideal_drives.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/loop/controller.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using tau::loop::CommandKind;
using tau::loop::Mode;

// The master's view for the diagnostics: three drives, read on the loop thread only.
class FixedStates final : public tau::service::DriveStatesSource {
 public:
  FixedStates() { states_.count = 3; }
  [[nodiscard]] const tau::canopen::DriveStates& states() const noexcept override {
    return states_;
  }

 private:
  tau::canopen::DriveStates states_{};
};

tau::loop::RtOptions unprivileged() {
  tau::loop::RtOptions rt;
  rt.lock_memory = false;  // do not lock the test process
  rt.tune_malloc = false;
  rt.prefault_stack_kib = 64;
  return rt;
}

tau::loop::ControllerConfig controller_config() {
  tau::loop::ControllerConfig c;
  c.overrun_burst = 0;  // a test thread on a shared (and sanitised) machine: late cycles happen
  return c;
}

// Polls `done` from this thread until it holds or `limit` passes.
template <class F>
bool wait_for(F done, std::chrono::seconds limit = std::chrono::seconds(60)) {
  const auto end = Clock::now() + limit;
  while (!done()) {
    if (Clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

TEST(LoopThread, EnablesReportsDiagnosticsAndFaultsAcrossThreads) {
  const auto& geometry = tau::kin::reference_geometry();
  tau::test::IdealDrives bus(tau::kin::nominal_ik(geometry, tau::loop::Vec3(1.35, 0, 0)).theta_rad);
  FixedStates states;
  tau::loop::Controller controller(geometry, nullptr, controller_config());
  tau::service::LoopThread loop(controller, bus, states, 1'000'000, unprivileged());

  std::vector<std::string> failures;
  ASSERT_TRUE(wait_for([&] { return loop.take_setup_failures(failures); }));
  tau::loop::Command enable;
  enable.client_id = 7;
  enable.seq = 1;
  enable.kind = CommandKind::kEnable;
  ASSERT_TRUE(controller.commands().try_push(enable));
  ASSERT_TRUE(wait_for([&] { return loop.mode() == Mode::kHolding; }))
      << "mode " << tau::loop::to_string(loop.mode());
  tau::loop::Reply reply{};
  ASSERT_TRUE(wait_for([&] { return controller.replies().try_pop(reply); }));
  EXPECT_EQ(reply.seq, 1U);
  EXPECT_TRUE(reply.accepted);

  // One second of loop time: the diagnostics ring carries it, with the drives' view.
  auto diag = std::make_unique<tau::service::LoopDiagnostics>();
  ASSERT_TRUE(wait_for([&] { return loop.pop_diagnostics(*diag); }));
  EXPECT_GT(diag->cycles, 0U);
  EXPECT_EQ(diag->drives.count, 3U);
  EXPECT_GT(diag->latency.count(), 0U);
  const auto timing = loop.timing();
  EXPECT_GE(timing.max_latency_ns, 0);

  // A drive fault set from this thread: the loop enters fault and reports the drives once.
  bus.fault.store(true, std::memory_order_relaxed);
  ASSERT_TRUE(wait_for([&] { return loop.mode() == Mode::kFault; }));
  tau::canopen::DriveStates report{};
  ASSERT_TRUE(wait_for([&] { return loop.pop_fault_report(report); }));
  EXPECT_EQ(report.count, 3U);

  const std::uint64_t cycles = loop.cycles();
  loop.stop();
  EXPECT_GE(loop.cycles(), cycles);
  EXPECT_GT(loop.run_latency().count(), 0U);
  EXPECT_GT(loop.run_time_ns(), 0);
}

}  // namespace
