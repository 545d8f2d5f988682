#include "tau/service/loop_thread.hpp"

#include "tau/loop/cyclic.hpp"

namespace tau::service {

LoopThread::LoopThread(loop::Controller& controller, loop::DriveBus& bus,
                       const DriveStatesSource& drives, std::int64_t period_ns,
                       const loop::RtOptions& rt, FlightRecorder* recorder)
    : controller_(controller),
      bus_(bus),
      drives_(drives),
      recorder_(recorder),
      period_ns_(period_ns),
      rt_(rt) {
  mode_.store(static_cast<int>(controller.mode()));
  thread_ = std::thread([this] { run(); });
}

LoopThread::~LoopThread() {
  stop();
}

void LoopThread::stop() noexcept {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

bool LoopThread::take_setup_failures(std::vector<std::string>& out) {
  if (!setup_done_.load(std::memory_order_acquire)) return false;
  out = std::move(setup_failures_);
  setup_failures_.clear();
  return true;
}

void LoopThread::run() noexcept {
  try {
    setup_failures_ = loop::setup_realtime(rt_).failed;  // validated with the configuration
  } catch (const std::exception& e) {
    setup_failures_ = {e.what()};
  }
  setup_done_.store(true, std::memory_order_release);
  loop::CyclicTimer<> timer(period_ns_);
  timer.start();
  loop::Mode previous = controller_.mode();
  LoopDiagnostics& diag = *collecting_;
  LoopDiagnostics& run_diag = *whole_run_;
  std::int64_t second_start = loop::MonotonicClock::now_ns();
  std::int64_t first_deadline = 0;
  std::int64_t last_deadline = 0;
  std::array<std::uint32_t, canopen::kMaxDrives> emcy_seen{};
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t deadline = timer.wait_next();
    if (first_deadline == 0) first_deadline = deadline;
    last_deadline = deadline;
    if (timer.stats().cycles > 1) {
      diag.compute.record(timer.stats().last_compute_ns);
      run_diag.compute.record(timer.stats().last_compute_ns);
    }
    diag.latency.record(timer.stats().last_latency_ns);
    run_diag.latency.record(timer.stats().last_latency_ns);
    controller_.step(deadline, bus_);
    const canopen::DriveStates& states = drives_.states();
    if (recorder_ != nullptr) {
      recorder_->record(make_flight_record(deadline, timer.stats(), controller_, states));
    }
    for (std::size_t i = 0; i < states.count; ++i) {
      const canopen::DriveState& d = states.drives[i];
      if (d.emcy_count != emcy_seen[i]) {
        emcy_seen[i] = d.emcy_count;
        auto& h = diag.emcy_history[i];
        for (std::size_t k = h.size() - 1; k > 0; --k) h[k] = h[k - 1];
        h[0] = d.last_emcy_code;
      }
    }
    if (deadline - second_start >= 1'000'000'000) {
      diag.drives = states;
      diag.stamp_ns = deadline;
      diag.period_ns = deadline - second_start;
      diag.cycles = timer.stats().cycles;
      diag.overruns = timer.stats().overruns;
      (void)diagnostics_->try_push(diag);  // the middleware takes one a second; else skipped
      const auto history = diag.emcy_history;
      diag.latency.clear();
      diag.compute.clear();
      diag.emcy_history = history;
      second_start = deadline;
    }
    const loop::Mode mode = controller_.mode();
    if (mode == loop::Mode::kFault && previous != loop::Mode::kFault) {
      (void)fault_reports_->try_push(drives_.states());
      if (recorder_ != nullptr) recorder_->on_fault(controller_.fault_code());
    }
    previous = mode;
    cycles_.store(timer.stats().cycles, std::memory_order_relaxed);
    overruns_.store(timer.stats().overruns, std::memory_order_relaxed);
    max_latency_.store(timer.stats().max_latency_ns, std::memory_order_relaxed);
    mode_.store(static_cast<int>(mode), std::memory_order_relaxed);
  }
  if (recorder_ != nullptr) recorder_->finish();  // a fault's recording still due is made now
  // For the run's summary (read after stop()): how long the loop ran, its cycles and overruns.
  run_diag.stamp_ns = last_deadline;
  run_diag.period_ns = last_deadline - first_deadline;
  run_diag.cycles = timer.stats().cycles;
  run_diag.overruns = timer.stats().overruns;
}

}  // namespace tau::service
