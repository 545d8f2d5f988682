#pragma once
// The screen of `tau-cell watch`: state, diagnostics and the last events, drawn as text.
#include <cstddef>
#include <deque>
#include <optional>
#include <string>

#include "tau.h"  // generated from idl/tau.idl

namespace tau::cell {

/// What the screen shows.
struct WatchView {
  static constexpr std::size_t kEvents = 5;
  std::optional<tau_msg_RobotState> state;
  double state_age_s = 0.0;  ///< since the latest state arrived
  std::optional<tau_msg_Diagnostics> diagnostics;
  double diagnostics_age_s = 0.0;
  std::deque<tau_msg_Event> events;  ///< the last kEvents, oldest first
  std::uint64_t events_lost = 0;
  std::string title;  ///< "robot 1, domain 0, prefix tau"

  /// Adds an event, keeping only the last kEvents.
  void add_event(const tau_msg_Event& e);
};

/// The screen's text (lines ending in '\n', no terminal control codes).
[[nodiscard]] std::string render_watch(const WatchView& view);

/// The ANSI sequence that moves the cursor home and clears the screen.
inline constexpr const char* kClearScreen = "\x1b[H\x1b[2J";

}  // namespace tau::cell
