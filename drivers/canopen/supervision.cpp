#include "tau/canopen/supervision.hpp"

namespace tau::canopen {

void arm(DriveState& d, Watch& w, std::int64_t now_ns) noexcept {
  w.expect_operational = true;
  w.last_heartbeat_ns = now_ns;  // heartbeat supervision starts now
  w.nmt_start_ns = now_ns;
  w.operational_seen = false;
  w.tpdo1_since_sync = true;  // nothing can have answered a SYNC yet
  d.tpdo1_missed_cycles = 0;
  d.active_faults &= ~(kFaultRemoteReset | kFaultNmtState | kFaultConfig | kFaultSilent | kFaultHeartbeat);
}

std::uint32_t on_heartbeat(DriveState& d, Watch& w, const DriveConfig& config, NmtState state,
                           std::int64_t now_ns) noexcept {
  d.heartbeat_seen = true;
  d.nmt = state;
  w.last_heartbeat_ns = now_ns;
  d.active_faults &= ~kFaultHeartbeat;
  if (state == NmtState::kOperational) {
    w.operational_seen = true;
    d.active_faults &= ~kFaultNmtState;
    return 0;
  }
  // A heartbeat sent before the drive processed our NMT start is not a fault; one after
  // Operational was seen (or long after the start) is.
  const std::int64_t grace_ns = static_cast<std::int64_t>(config.heartbeat_timeout_ms) * kNsPerMs;
  if (w.expect_operational && (w.operational_seen || now_ns > w.nmt_start_ns + grace_ns)) return kFaultNmtState;
  return 0;
}

std::uint32_t on_emcy(DriveState& d, const Emcy& e) noexcept {
  ++d.emcy_count;
  d.last_emcy_code = e.error_code;
  d.last_emcy_register = e.error_register;
  if (e.error_code != kEmcyNoError) return kFaultEmcy;
  d.active_faults &= ~kFaultEmcy;  // "error reset / no error"
  return 0;
}

}  // namespace tau::canopen
