#pragma once
// The real-time thread's work: Controller::step() on absolute CLOCK_MONOTONIC deadlines over a
// drive bus (the CANopen one in the service), SCHED_FIFO and CPU pinning when permitted. Other
// threads see only its counters (atomics) and, on every entry into fault, a copy of the master's
// view of the drives (an SPSC ring) to log; every cycle goes into the flight recorder.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "tau/canopen/drive_state.hpp"
#include "tau/loop/controller.hpp"
#include "tau/loop/histogram.hpp"
#include "tau/loop/mailbox.hpp"
#include "tau/loop/rt_setup.hpp"
#include "tau/service/drive_states_source.hpp"
#include "tau/service/flight_recorder.hpp"
#include "tau/service/middleware.hpp"

namespace tau::service {

/// What the loop thread hands the middleware once a second for the diagnostics topic.
struct LoopDiagnostics {
  loop::DurationHistogram latency;  ///< wake-up latency over the second
  loop::DurationHistogram compute;  ///< compute time (wake-up to the next wait) over the second
  canopen::DriveStates drives{};    ///< the master's view at the end of the second
  std::int64_t stamp_ns = 0;
  std::int64_t period_ns = 0;       ///< how long the second really was [ns]
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;
  /// The last EMCY codes per drive, newest first (seen cycle by cycle).
  std::array<std::array<std::uint16_t, 4>, canopen::kMaxDrives> emcy_history{};
};

class LoopThread {
 public:
  /// `controller`, `bus` and `drives` must outlive this object; `drives` is read after each
  /// cycle for the diagnostics and the fault reports (often the bus itself). Every cycle goes
  /// into `recorder` unless it is null (it must outlive this object too). Starts the thread.
  LoopThread(loop::Controller& controller, loop::DriveBus& bus, const DriveStatesSource& drives,
             std::int64_t period_ns, const loop::RtOptions& rt, FlightRecorder* recorder = nullptr);
  /// Stops and joins the thread.
  ~LoopThread();
  LoopThread(const LoopThread&) = delete;
  LoopThread& operator=(const LoopThread&) = delete;

  /// Ends the loop after the current cycle and joins the thread (idempotent).
  void stop() noexcept;

  [[nodiscard]] std::uint64_t cycles() const noexcept {
    return cycles_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] loop::Mode mode() const noexcept {
    return static_cast<loop::Mode>(mode_.load(std::memory_order_relaxed));
  }
  [[nodiscard]] LoopTiming timing() const noexcept {
    return {overruns_.load(std::memory_order_relaxed),
            max_latency_.load(std::memory_order_relaxed)};
  }
  /// What the real-time setup could not have (no privileges, ...), once the thread has started.
  [[nodiscard]] bool take_setup_failures(std::vector<std::string>& out);
  /// The master's view of the drives at an entry into fault; false when there is none.
  [[nodiscard]] bool pop_fault_report(canopen::DriveStates& out) noexcept {
    return fault_reports_->try_pop(out);
  }
  /// Wake-up latency and compute time over the whole run, for the log at the end: read only
  /// after stop() (the loop thread writes them without synchronisation).
  [[nodiscard]] const loop::DurationHistogram& run_latency() const noexcept {
    return whole_run_->latency;
  }
  [[nodiscard]] const loop::DurationHistogram& run_compute() const noexcept {
    return whole_run_->compute;
  }
  /// From the first cycle's deadline to the last's [ns]; read only after stop().
  [[nodiscard]] std::int64_t run_time_ns() const noexcept { return whole_run_->period_ns; }
  /// The diagnostics of the last second, once per second; false when none is new.
  [[nodiscard]] bool pop_diagnostics(LoopDiagnostics& out) noexcept {
    return diagnostics_->try_pop(out);
  }

 private:
  void run() noexcept;

  loop::Controller& controller_;
  loop::DriveBus& bus_;
  const DriveStatesSource& drives_;
  FlightRecorder* recorder_;
  std::int64_t period_ns_;
  loop::RtOptions rt_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> cycles_{0};
  std::atomic<std::uint64_t> overruns_{0};
  std::atomic<std::int64_t> max_latency_{0};
  std::atomic<int> mode_{0};
  std::atomic<bool> setup_done_{false};
  std::vector<std::string> setup_failures_;  ///< written before setup_done_, read after
  std::unique_ptr<loop::SpscRing<canopen::DriveStates, 4>> fault_reports_ =
      std::make_unique<loop::SpscRing<canopen::DriveStates, 4>>();
  std::unique_ptr<loop::SpscRing<LoopDiagnostics, 2>> diagnostics_ =
      std::make_unique<loop::SpscRing<LoopDiagnostics, 2>>();
  std::unique_ptr<LoopDiagnostics> collecting_ = std::make_unique<LoopDiagnostics>();
  std::unique_ptr<LoopDiagnostics> whole_run_ = std::make_unique<LoopDiagnostics>();
  std::thread thread_;
};

}  // namespace tau::service
