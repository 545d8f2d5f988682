#pragma once
// Supervision of one drive, from what arrives and what is due: heartbeat consumer, NMT state,
// EMCY, TPDO1 freshness per SYNC (silence), statusword faults, following error and "target
// ignored" (not following), and the latching of FaultBit causes (DriveState::faults keeps a
// cause until a fault reset finds it gone, active_faults is what is present now). The checks
// return the causes they found; the master latches them with latch() and, with
// stop_all_on_fault, quick-stops every drive on a new cause (stop_on_fault()). No I/O, no
// clock of its own; all real-time safe.
#include <cstdint>

#include "tau/canopen/config.hpp"
#include "tau/canopen/drive_state.hpp"
#include "tau/canopen/frames.hpp"

namespace tau::canopen {

/// What supervision remembers per drive besides the reported DriveState.
struct Watch {
  bool expect_operational = false;  ///< NMT start sent: heartbeat, NMT state and PDOs are watched
  bool operational_seen = false;    ///< an Operational heartbeat since the last NMT start
  bool tpdo1_since_sync = false;    ///< a TPDO1 arrived since the last SYNC
  bool clearing = false;            ///< a fault reset runs: causes that disappear are unlatched
  std::uint32_t syncs_checked = 0;  ///< TPDO1 checks since the fault reset began (saturates)
  std::int64_t last_heartbeat_ns = 0;
  std::int64_t nmt_start_ns = 0;
  std::uint32_t not_following = 0;  ///< consecutive cycles enabled with bit 12 = 0
};

// The small ones are inline: they run for every drive in every cycle.

/// Latches `bits` (also as active); true when one of them was not latched before.
inline bool latch_causes(DriveState& drive, std::uint32_t bits) noexcept {
  drive.active_faults |= bits;
  const std::uint32_t fresh = bits & ~drive.faults;
  drive.faults |= bits;
  return fresh != 0;
}
/// The master's reaction to a new cause anywhere: a drive asked to enable is quick-stopped
/// (true when it was).
inline bool stop_on_fault(DriveState& drive) noexcept {
  if (drive.request != Request::kEnable) return false;
  drive.request = Request::kQuickStop;
  return true;
}

/// NMT start sent at `now_ns`: supervision starts afresh (causes that persist come back).
void arm(DriveState& drive, Watch& watch, std::int64_t now_ns) noexcept;
/// A heartbeat other than boot-up; returns the causes to latch.
[[nodiscard]] std::uint32_t on_heartbeat(DriveState& drive, Watch& watch, const DriveConfig& config,
                                         NmtState state, std::int64_t now_ns) noexcept;
/// An EMCY; returns the causes to latch.
[[nodiscard]] std::uint32_t on_emcy(DriveState& drive, const Emcy& emcy) noexcept;
/// After the frames of a cycle: heartbeat timeout and the statusword; returns the causes to latch.
[[nodiscard]] inline std::uint32_t check_drive(DriveState& d, Watch& w, const DriveConfig& config,
                                               std::uint32_t not_following_fault_cycles,
                                               std::int64_t now_ns) noexcept {
  using cia402::PowerState;
  if (!w.expect_operational) return 0;
  std::uint32_t found = 0;
  const std::int64_t timeout = static_cast<std::int64_t>(config.heartbeat_timeout_ms) * kNsPerMs;
  if (now_ns - w.last_heartbeat_ns > timeout) found |= kFaultHeartbeat;
  if (!d.position_valid) return found;
  const PowerState p = d.power;  // decoded with the TPDO (refresh_feedback)
  if (p == PowerState::kFault || p == PowerState::kFaultReactionActive) {
    found |= kFaultDrive;
  } else {
    d.active_faults &= ~kFaultDrive;
  }
  const bool enabled = p == PowerState::kOperationEnabled;
  if (enabled && (d.statusword & cia402::kSwFollowingError) != 0) {
    found |= kFaultFollowingError;
  } else {
    d.active_faults &= ~kFaultFollowingError;
  }
  if (enabled && (d.statusword & cia402::kSwFollowingTarget) == 0) {
    if (++w.not_following >= not_following_fault_cycles) found |= kFaultNotFollowing;
  } else {
    w.not_following = 0;
    d.active_faults &= ~kFaultNotFollowing;
  }
  return found;
}
/// Before a SYNC: did the previous SYNC get its TPDO1? Returns the causes to latch.
[[nodiscard]] inline std::uint32_t check_tpdo1(DriveState& drive, Watch& watch,
                                               std::uint32_t tpdo_timeout_cycles) noexcept {
  const bool answered = watch.tpdo1_since_sync;
  watch.tpdo1_since_sync = false;
  if (answered) {
    drive.tpdo1_missed_cycles = 0;
    drive.active_faults &= ~kFaultSilent;
    return 0;
  }
  return ++drive.tpdo1_missed_cycles >= tpdo_timeout_cycles ? kFaultSilent : 0U;
}
/// A fault reset begins: causes that go away while it runs are unlatched (settle_reset).
inline void begin_reset(DriveState& drive, Watch& watch) noexcept {
  drive.faults = drive.active_faults;  // keep only the causes still present ...
  watch.clearing = true;               // ... and drop those that go away while the reset runs
  watch.syncs_checked = 0;
}
/// After the TPDO1 check of a cycle (check_tpdo1), for a drive whose PDOs are watched.
inline void count_reset_sync(Watch& watch) noexcept {
  if (watch.clearing && watch.syncs_checked < 0xFFFFU) ++watch.syncs_checked;
}
/// Whether a reset of a drive whose PDOs are watched has seen enough SYNCs to settle: the TPDO1
/// check of the SYNC sent in the reset's own cycle has run and, while the drive is latched
/// silent, as many SYNCs as made it silent (`tpdo_timeout_cycles`): a drive that answers again
/// only now (its cause removed just before the reset, its answers late behind a busy host) gets
/// the chance that silence itself was given before the reset settles.
[[nodiscard]] inline bool reset_saw_enough_syncs(const DriveState& drive, const Watch& watch,
                                                 std::uint32_t tpdo_timeout_cycles) noexcept {
  if (watch.syncs_checked < 2) return false;
  return (drive.faults & kFaultSilent) == 0 || watch.syncs_checked >= tpdo_timeout_cycles;
}
/// During a fault reset: unlatches the causes that went away; ends with the reset (`settled`).
inline void settle_reset(DriveState& drive, Watch& watch, bool settled) noexcept {
  if (!watch.clearing) return;
  drive.faults &= drive.active_faults;
  if (settled) watch.clearing = false;
}

}  // namespace tau::canopen
