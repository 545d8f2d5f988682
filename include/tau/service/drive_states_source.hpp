#pragma once
// Where the loop thread reads the drives' own state (the master's view: NMT and CiA 402 state,
// faults, EMCY codes, counters) for the diagnostics topic and the fault reports, after each
// cycle. The drive bus the loop steps is a separate interface (loop::DriveBus): the loop thread
// needs both, and CanopenDriveBus is both.
#include "tau/canopen/drive_state.hpp"

namespace tau::service {

class DriveStatesSource {
 public:
  virtual ~DriveStatesSource() = default;
  /// The drives' state after the last cycle's read (read on the loop thread; copy it to hand it
  /// to another). Real-time: noexcept, no allocation.
  [[nodiscard]] virtual const canopen::DriveStates& states() const noexcept = 0;
};

}  // namespace tau::service
