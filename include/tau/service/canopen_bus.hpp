#pragma once
// The loop's DriveBus over the CANopen master: the loop's requests -> CiA 402 requests (every
// cycle; the master keeps the one per-drive request), the master's per-drive supervision -> one
// feedback with a static fault text. Radians pass through: the master owns the axis scales. The
// loop's cycle time is handed down, no clock is read here. Real-time: both DriveBus calls are
// noexcept and allocation-free.
#include <cstdint>
#include <memory>
#include <string>

#include "tau/canopen/channel.hpp"
#include "tau/canopen/master.hpp"
#include "tau/loop/drive_bus.hpp"
#include "tau/service/drive_states_source.hpp"

namespace tau::fake {
class DriveRunner;
}

namespace tau::service {

struct ServiceConfig;

/// The master's CAN channel as `[can] interface` names it: a SocketCAN endpoint on the
/// interface, or for "mem:NAME" an in-memory bus (tau/canopen/mem_bus.hpp) with the fake
/// drives of the configured nodes running on its other end in their own thread (tau-fake-
/// drive's defaults; SCHED_FIFO 30, the simulated cell's, when the loop is real-time).
class BusChannel {
 public:
  /// Opens the channel and, on a mem: bus, starts the fake drives. Throws std::system_error
  /// or std::runtime_error naming what failed. Not real-time.
  explicit BusChannel(const ServiceConfig& config);
  ~BusChannel();
  BusChannel(const BusChannel&) = delete;
  BusChannel& operator=(const BusChannel&) = delete;

  [[nodiscard]] canopen::Channel& channel() noexcept { return *channel_; }
  /// The fake drives on a mem: bus; null on SocketCAN.
  [[nodiscard]] fake::DriveRunner* fake_drives() noexcept { return fake_drives_.get(); }
  /// One line for the log: what the master runs on.
  [[nodiscard]] const std::string& description() const noexcept { return description_; }

 private:
  std::unique_ptr<fake::DriveRunner> fake_drives_;
  std::unique_ptr<canopen::Channel> channel_;
  std::string description_;
};

class CanopenDriveBus final : public loop::DriveBus, public DriveStatesSource {
 public:
  struct Config {
    /// Feedback counts as valid while every drive answered one of the last
    /// feedback_max_missed_syncs + 1 SYNCs (1: the last or the one before, since three answers
    /// may straddle a cycle boundary; longer silence becomes the master's kFaultSilent).
    std::uint32_t feedback_max_missed_syncs = 1;
  };

  /// `master` must be started and outlive this object.
  CanopenDriveBus(canopen::Master& master, const Config& config) noexcept
      : master_(master), max_missed_(config.feedback_max_missed_syncs) {}

  void read_feedback(std::int64_t now_ns, loop::DriveFeedback& out) noexcept override;
  void write_request(std::int64_t now_ns, const loop::DriveRequest& request) noexcept override;

  /// The master's view after the last read (for diagnostics off the loop thread: copy it).
  [[nodiscard]] const canopen::DriveStates& states() const noexcept override { return states_; }

  /// Static text and a code for the first latched fault in `states` (drive index in bits 24..31,
  /// FaultBit index in 16..23, last EMCY code in 0..15).
  static void describe(const canopen::DriveStates& states, std::uint32_t& code,
                       const char*& text) noexcept;

 private:
  canopen::Master& master_;
  std::uint32_t max_missed_;
  canopen::DriveStates states_{};
  bool fault_reset_requested_ = false;  ///< for the rising edge of the loop's fault_reset
};

}  // namespace tau::service
