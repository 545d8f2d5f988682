#include "tau/service/loop_thread.hpp"

#include "tau/loop/cyclic.hpp"

namespace tau::service {

LoopThread::LoopThread(loop::Controller& controller, CanopenDriveBus& bus, std::int64_t period_ns,
                       const loop::RtOptions& rt)
    : controller_(controller), bus_(bus), period_ns_(period_ns), rt_(rt) {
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
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t deadline = timer.wait_next();
    controller_.step(deadline, bus_);
    const loop::Mode mode = controller_.mode();
    if (mode == loop::Mode::kFault && previous != loop::Mode::kFault) {
      (void)fault_reports_->try_push(bus_.states());
    }
    previous = mode;
    cycles_.store(timer.stats().cycles, std::memory_order_relaxed);
    overruns_.store(timer.stats().overruns, std::memory_order_relaxed);
    max_latency_.store(timer.stats().max_latency_ns, std::memory_order_relaxed);
    mode_.store(static_cast<int>(mode), std::memory_order_relaxed);
  }
}

}  // namespace tau::service
