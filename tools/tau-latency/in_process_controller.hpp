#pragma once
// tau-controller's parts in one process for measurement: the loop, the CANopen master on an
// in-memory bus with the fake drives on its other end (tau::service::BusChannel), the
// middleware and the robot's DDS endpoint, wired as controller/service/main.cpp wires them,
// and a thread that runs the middleware as main()'s serve() does (without systemd and the
// controlled stop on a signal). The fake drives' RPDO1 record (DriveRunner::targets()) is
// what tau-latency times the commands against. On a SocketCAN interface (the vcan guest) the
// drives are another process's (tau-fake-drive, its --target-log is the record).
#include <atomic>
#include <memory>
#include <string>
#include <thread>

#include "tau/canopen/master.hpp"
#include "tau/dds/dds.hpp"
#include "tau/fake/runner.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/loop/controller.hpp"
#include "tau/service/canopen_bus.hpp"
#include "tau/service/config.hpp"
#include "tau/service/loop_thread.hpp"
#include "tau/service/middleware.hpp"

namespace tau::latency {

class InProcessController {
 public:
  /// Starts everything: DDS participant, bus and fake drives, master start-up (SDO, NMT),
  /// loop thread, middleware thread, on `config.interface` (SocketCAN or "mem:NAME"). Throws what
  /// the parts throw (std::runtime_error and its kin) naming the failure.
  explicit InProcessController(service::ServiceConfig config);
  /// Stops the middleware thread and the loop, releases the drives (pre-operational).
  ~InProcessController();
  InProcessController(const InProcessController&) = delete;
  InProcessController& operator=(const InProcessController&) = delete;

  /// The fake drives on a mem: bus's other end; null on SocketCAN.
  [[nodiscard]] fake::DriveRunner* drives() noexcept { return channel_->fake_drives(); }
  [[nodiscard]] const service::ServiceConfig& config() const noexcept { return config_; }
  /// One line: the bus, the drives' thread and the loop thread's real-time setup.
  [[nodiscard]] std::string description() const;
  [[nodiscard]] service::LoopTiming timing() const noexcept { return loop_->timing(); }
  [[nodiscard]] std::uint64_t cycles() const noexcept { return loop_->cycles(); }

 private:
  void serve() noexcept;

  service::ServiceConfig config_;
  kin::Geometry geometry_;
  std::unique_ptr<loop::Controller> controller_;
  std::unique_ptr<dds::RobotEndpoint> endpoint_;
  std::unique_ptr<service::BusChannel> channel_;
  std::unique_ptr<canopen::Master> master_;
  std::unique_ptr<service::Middleware> middleware_;
  std::unique_ptr<service::CanopenDriveBus> bus_;
  std::unique_ptr<service::LoopThread> loop_;
  std::atomic<bool> stop_{false};
  std::thread serve_thread_;
  std::string rt_failures_;  ///< what the loop's real-time setup could not have (serve thread)
  std::atomic<bool> rt_reported_{false};
};

}  // namespace tau::latency
