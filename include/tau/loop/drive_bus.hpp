#pragma once
// The drive bus the loop talks to: what it asks of the three drives each cycle and what they
// report. Implemented by the service over the CANopen master, and by the ideal drives of the
// tests (tests/support/ideal_drives.hpp). Names no CAN type.
#include <array>
#include <cstdint>

namespace tau::loop {

/// What the loop asks of the three drives this cycle.
struct DriveRequest {
  std::array<double, 3> theta_rad{};  ///< joint setpoints [rad] (arm angle, not drive counts)
  bool enable = false;                ///< reach / stay in Operation enabled
  /// A category 0 stop: Disable voltage to every drive now (power removed at once, no ramp);
  /// outranks enable.
  bool power_off = false;
  bool fault_reset = false;           ///< request a fault reset (the driver makes the edge)
};

/// What the drives reported in this cycle.
struct DriveFeedback {
  std::array<double, 3> theta_rad{};        ///< actual joint positions [rad]
  std::array<std::uint16_t, 3> statusword{};  ///< CiA 402 statusword per drive
  bool valid = false;         ///< all three drives reported fresh data this cycle
  bool enabled = false;       ///< all three in Operation enabled and following the target
  bool fault = false;         ///< any drive or the bus in fault (latched by the driver)
  /// Bit i: drive i (arm i + 1) reports safe torque off (its power stage cannot be enabled).
  /// Not a fault of the bus: present while the drive's STO input is.
  std::uint8_t sto_mask = 0;
  /// The drives' own part of a fault reset still runs (a drive configured again after it
  /// rebooted, left Operational or lost its heartbeat; a silent drive given its SYNCs to answer
  /// again): the reset's outcome is not known until it is done. The bus bounds it.
  bool recovering = false;
  std::uint32_t fault_code = 0;     ///< first fault (e.g. EMCY code, or a bus fault code)
  const char* fault_text = "";      ///< static text for fault_code
};

/// Implemented by the service over the CANopen master (and by in-process fakes in tests).
class DriveBus {
 public:
  virtual ~DriveBus() = default;
  /// Reads what arrived since the last cycle; `now_ns` is the loop's cycle time
  /// (CLOCK_MONOTONIC [ns]), the bus reads no clock of its own. Real-time: noexcept, non-blocking.
  virtual void read_feedback(std::int64_t now_ns, DriveFeedback& out) noexcept = 0;
  /// Sends this cycle's request (SYNC, setpoints) at the loop's cycle time `now_ns`
  /// (CLOCK_MONOTONIC [ns]). Real-time: noexcept, non-blocking.
  virtual void write_request(std::int64_t now_ns, const DriveRequest& request) noexcept = 0;
};

}  // namespace tau::loop
