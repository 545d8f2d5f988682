#pragma once
// Fault codes the loop itself raises (drive faults pass through with their own codes).
#include <cstdint>

namespace tau::loop {

enum LoopFault : std::uint32_t {
  kFaultEnableTimeout = 0xF0000001,
  kFaultFollowingError = 0xF0000002,
  kFaultFeedbackLost = 0xF0000003,
  kFaultIkFailed = 0xF0000004,
  kFaultJointStep = 0xF0000005,
  kFaultDriveDisabled = 0xF0000006,
  /// Safe torque off appeared while enabled: power removed from all drives at once (stop
  /// category 0); the text names the drive (sto_text()).
  kFaultSafeTorqueOff = 0xF0000007,
  kFaultOverrunBurst = 0xF0000008,  ///< [stops] overrun_burst = 0: a category 0 stop
};

/// One static text for the first drive in `sto_mask` (DriveFeedback::sto_mask; drive N = arm N,
/// the N-th of [drives] nodes): the reason of a refused ENABLE and the STO fault's text.
[[nodiscard]] inline const char* sto_text(std::uint8_t sto_mask) noexcept {
  if ((sto_mask & 1U) != 0) return "drive 1: safe torque off (STO) is active";
  if ((sto_mask & 2U) != 0) return "drive 2: safe torque off (STO) is active";
  if ((sto_mask & 4U) != 0) return "drive 3: safe torque off (STO) is active";
  return "";
}

}  // namespace tau::loop
