// The controller's stops by category (IEC 60204-1; the table is tau/loop/stops.hpp): what a
// cause's configured category does, and the timing supervision that can ask for one.
#include <bit>

#include "tau/loop/controller.hpp"

namespace tau::loop {

void Controller::note_stop(StopCategory category) noexcept {
  motion_.after_stop.category = static_cast<std::int16_t>(category);
}

void Controller::controlled_stop(StopCategory category) noexcept {
  if (moving()) {
    if (category == StopCategory::k1) motion_.after_stop.disable = true;
    stop_motion();
  } else if (category == StopCategory::k1 &&
             (mode_ == Mode::kHolding || mode_ == Mode::kEnabling)) {
    set_mode(Mode::kDisabled);  // at rest already: power off now
  }
}

void Controller::stop_for(StopCause cause, EventKind kind, const char* text) noexcept {
  const StopCategory category = config_.stops[cause];
  if (category == StopCategory::k0) {
    // Only a cause whose row allows 0 gets here ([stops] are validated): overrun_burst.
    return enter_fault(kFaultOverrunBurst, text);
  }
  note_stop(category);
  event(kind, motion_.move.client_id, motion_.move.seq, 0, text);
  controlled_stop(category);
}

// Late cycles (an overrun each): a burst of them while the drives are powered stops the robot.
void Controller::supervise_timing() noexcept {
  watch_.late_cycles = watch_.late_cycles << 1U | (clock_.late() ? 1U : 0U);
  if (config_.overrun_burst == 0 || std::popcount(watch_.late_cycles) < config_.overrun_burst) {
    return;
  }
  watch_.late_cycles = 0;  // one stop per burst
  if (mode_ == Mode::kHolding || moving()) {
    stop_for(StopCause::kOverrunBurst, EventKind::kStop,
             "overrun burst: [loop] overrun_burst of the last 64 cycles came late");
  }
}

void Controller::handle_shutdown() noexcept {
  if (mode_ == Mode::kDisabled || mode_ == Mode::kFault) return;
  stop_for(StopCause::kShutdown, EventKind::kStop,
           "the service is stopping (SIGTERM/SIGINT): stop on the path, then power off");
}

}  // namespace tau::loop
