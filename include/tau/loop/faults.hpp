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
  kFaultOverrunBurst = 0xF0000008,  ///< [stops] overrun_burst = 0: a category 0 stop
};

}  // namespace tau::loop
