#pragma once
// The tests' one ideal drive bus: three drives behind the loop's DriveBus, with no CAN. They
// reach Operation enabled after kEnableCycles cycles asked to enable (without quick stop), then
// are at every setpoint at once. A fault set by the test (also from another thread: `fault` is
// atomic) is reported with fault_code / fault_text until a fault reset clears it (when
// clear_on_reset). Drives in STO (sto_mask) report it and do not enable. The CANopen-level double
// is tests/support/sim_bus.hpp.
#include <algorithm>
#include <atomic>
#include <cstdint>

#include "tau/kin/geometry.hpp"
#include "tau/loop/drive_bus.hpp"

namespace tau::test {

class IdealDrives final : public loop::DriveBus {
 public:
  static constexpr int kEnableCycles = 3;
  static constexpr std::uint16_t kStatusEnabled = 0x1237;   ///< Operation enabled
  static constexpr std::uint16_t kStatusDisabled = 0x0250;  ///< Switch on disabled

  explicit IdealDrives(const kin::Vec3& theta0) : actual(theta0) {}

  void read_feedback(std::int64_t now_ns, loop::DriveFeedback& out) noexcept override {
    read_now_ns = now_ns;
    out.theta_rad = {actual.x() + offset, actual.y(), actual.z()};
    out.valid = !silent;
    out.enabled = enabled;
    const bool in_fault = fault.load(std::memory_order_relaxed);
    out.fault = in_fault;
    out.fault_code = in_fault ? fault_code : 0;
    out.fault_text = in_fault ? fault_text : "";
    const std::uint16_t sw = enabled ? kStatusEnabled : kStatusDisabled;
    out.statusword = {sw, sw, sw};
    out.recovering = recovering;
    out.sto_mask = sto_mask;
  }

  void write_request(std::int64_t now_ns, const loop::DriveRequest& r) noexcept override {
    write_now_ns = now_ns;
    last = r;
    ++writes;
    if (fault.load(std::memory_order_relaxed)) {
      if (r.fault_reset && clear_on_reset) fault.store(false, std::memory_order_relaxed);
      enabled = false;
      enable_counter = 0;
      return;
    }
    if (r.enable && !r.power_off && sto_mask == 0) {
      if (++enable_counter >= kEnableCycles) enabled = true;
    } else {
      enabled = false;
      enable_counter = 0;
    }
    if (enabled) {
      const kin::Vec3 next(r.theta_rad[0], r.theta_rad[1], r.theta_rad[2]);
      max_step = std::max(max_step, (next - actual).cwiseAbs().maxCoeff());
      actual = next;
    }
  }

  kin::Vec3 actual;           ///< the drives' joint positions [rad]
  loop::DriveRequest last{};  ///< the last request written
  std::atomic<bool> fault{false};
  std::uint32_t fault_code = 0x8611;
  const char* fault_text = "following error (EMCY 0x8611)";
  bool enabled = false;
  bool silent = false;         ///< no valid feedback
  bool clear_on_reset = true;  ///< a fault reset clears the fault
  bool recovering = false;     ///< as a drive configured again after a reset
  std::uint8_t sto_mask = 0;   ///< drives in safe torque off (bit i = drive i): cannot enable
  double offset = 0.0;         ///< added to joint 1's reported position (a following error)
  int enable_counter = 0;
  int writes = 0;
  double max_step = 0.0;          ///< the largest setpoint step while enabled [rad]
  std::int64_t read_now_ns = 0;   ///< time handed to the last read_feedback()
  std::int64_t write_now_ns = 0;  ///< time handed to the last write_request()
};

}  // namespace tau::test
