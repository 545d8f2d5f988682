// tau::service::LoopThread as the service runs it: the real-time thread steps the controller
// over ideal drives at 1 kHz while this thread does the middleware's part (commands into the
// ring, the counters, the diagnostics and fault-report rings, the setup failures). Every
// cross-thread access of the service is here, so the tsan preset (label `threads`) checks them.
// Waits on conditions with generous bounds, never on timing.
#include "tau/service/loop_thread.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "support/ideal_drives.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/loop/controller.hpp"
#include "tau/service/flight_dump.hpp"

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

// Issue 28 item 3: the loop thread writes every cycle into the flight recorder while this
// thread asks for recordings and a dumper thread writes them: the files hold consecutive
// cycles up to the request, and a fault's recording shows the fault after its window.
TEST(LoopThread, RecordsEveryCycleForTheFlightRecorderAcrossThreads) {
  const auto& geometry = tau::kin::reference_geometry();
  tau::test::IdealDrives bus(tau::kin::nominal_ik(geometry, tau::loop::Vec3(1.35, 0, 0)).theta_rad);
  FixedStates states;
  tau::loop::Controller controller(geometry, nullptr, controller_config());
  std::string dir = (std::filesystem::temp_directory_path() / "tau-loop-flight-XXXXXX").string();
  ASSERT_NE(::mkdtemp(dir.data()), nullptr);
  tau::service::FlightRecorder recorder(3000, 50);
  tau::service::FlightDumper dumper(recorder, {dir, 20});
  tau::service::LoopThread loop(controller, bus, states, 1'000'000, unprivileged(), &recorder);
  ASSERT_TRUE(wait_for([&] { return loop.cycles() > 200; }));
  tau::service::FlightFile file;
  for (std::uint64_t seq = 1; seq <= 3; ++seq) {
    ASSERT_TRUE(wait_for([&] { return recorder.request(9, seq); }));
    ASSERT_TRUE(wait_for([&] { return dumper.pop_finished(file); }));
    ASSERT_TRUE(file.error.empty()) << file.error;
    EXPECT_EQ(file.why.seq, seq);
    std::ifstream in(file.path);
    std::vector<std::uint64_t> cycles;
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] == '#' || line[0] == 't') continue;
      const std::size_t comma = line.find(',');
      cycles.push_back(std::stoull(line.substr(comma + 1)));
    }
    ASSERT_GT(cycles.size(), 100U);
    for (std::size_t i = 1; i < cycles.size(); ++i) {
      ASSERT_EQ(cycles[i], cycles[i - 1] + 1) << "a cycle missing in " << file.path;
    }
    EXPECT_EQ(cycles.back(), file.why.trigger_cycle);
  }
  bus.fault.store(true, std::memory_order_relaxed);
  ASSERT_TRUE(wait_for([&] { return loop.mode() == Mode::kFault; }));
  ASSERT_TRUE(wait_for([&] { return dumper.pop_finished(file); }));
  EXPECT_EQ(file.why.kind, tau::service::FlightTrigger::Kind::kFault);
  EXPECT_NE(file.why.fault_code, 0U);
  EXPECT_TRUE(file.error.empty()) << file.error;
  EXPECT_EQ(recorder.lost(), 0U);
  loop.stop();
  std::filesystem::remove_all(dir);
}

}  // namespace
