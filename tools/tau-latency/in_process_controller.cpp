#include "in_process_controller.hpp"

#include <cstdio>
#include <iostream>
#include <numbers>
#include <utility>
#include <vector>

#include "tau/service/drive_limits.hpp"

namespace tau::latency {
namespace {

// One line (one write, so it does not interleave with the client's) per entry into fault.
void log_fault(const canopen::DriveStates& report) {
  std::string line =
      "tau-latency: the loop entered fault at master cycle " + std::to_string(report.cycle);
  for (std::size_t i = 0; i < report.count; ++i) {
    const canopen::DriveState& d = report.drives[i];
    char text[400];
    char faults[160];
    canopen::describe_faults(d.faults, faults, sizeof faults);
    std::snprintf(text, sizeof text, "; drive %u: EMCY 0x%04x (%u), faults [%s]", d.node_id,
                  d.last_emcy_code, d.emcy_count, faults);
    line += text;
  }
  std::cerr << line + "\n";
}

}  // namespace

InProcessController::InProcessController(service::ServiceConfig config)
    : config_(std::move(config)),
      geometry_(kin::load_geometry_or_reference(config_.robot.geometry)) {
  service::set_position_limits(config_.master, geometry_.limits,
                               config_.position_limit_margin_deg * std::numbers::pi / 180.0);
  canopen::validate(config_.master);
  controller_ = std::make_unique<loop::Controller>(geometry_, nullptr, config_.controller);
  endpoint_ = std::make_unique<dds::RobotEndpoint>(config_.dds);
  channel_ = std::make_unique<service::BusChannel>(config_);
  master_ = std::make_unique<canopen::Master>(config_.master, channel_->channel());
  master_->start();
  middleware_ = std::make_unique<service::Middleware>(*endpoint_, *controller_, config_.dds,
                                                      config_.master.bitrate);
  bus_ = std::make_unique<service::CanopenDriveBus>(*master_, config_.bus);
  loop_ = std::make_unique<service::LoopThread>(*controller_, *bus_, *bus_,
                                                config_.master.cycle_period_ns, config_.rt);
  serve_thread_ = std::thread([this] { serve(); });
}

InProcessController::~InProcessController() {
  stop_.store(true);
  if (serve_thread_.joinable()) serve_thread_.join();
  loop_->stop();
  try {
    master_->release();  // pre-operational: no drive waits for our SYNC or heartbeat any more
  } catch (const std::exception& e) {
    std::cerr << "tau-latency: " << e.what() << "\n";
  }
}

std::string InProcessController::description() const {
  std::string rt = "loop thread SCHED_FIFO " + std::to_string(config_.rt.fifo_priority);
  if (config_.rt.fifo_priority == 0) rt = "loop thread default scheduling";
  if (rt_reported_.load() && !rt_failures_.empty()) rt += " (not had: " + rt_failures_ + ")";
  return channel_->description() + "; " + rt;
}

// The middleware as tau-controller's serve() runs it: commands in, replies, state and
// diagnostics out; the loop's setup failures and fault reports to the log.
void InProcessController::serve() noexcept {
  auto diagnostics = std::make_unique<service::LoopDiagnostics>();
  try {
    while (!stop_.load()) {
      middleware_->poll(10, true, loop_->timing());
      if (loop_->pop_diagnostics(*diagnostics)) middleware_->publish_diagnostics(*diagnostics);
      std::vector<std::string> failures;
      if (!rt_reported_.load() && loop_->take_setup_failures(failures)) {
        for (const std::string& f : failures) {
          rt_failures_ += (rt_failures_.empty() ? "" : "; ") + f;
        }
        rt_reported_.store(true);
      }
      canopen::DriveStates report;
      while (loop_->pop_fault_report(report)) log_fault(report);
    }
  } catch (const std::exception& e) {
    std::cerr << "tau-latency: middleware: " << e.what() << "\n";
  }
}

}  // namespace tau::latency
