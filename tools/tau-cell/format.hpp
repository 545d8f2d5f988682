#pragma once
// How tau-cell prints what the robot publishes: the state (text and JSON), events (text and
// JSON), the record file's rows, and the gap check of the event numbers. Pure functions.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "tau.h"  // generated from idl/tau.idl

namespace tau::cell {

/// Appends printf-formatted text to `out` (at most 511 characters per call); append_line()
/// adds a newline.
[[gnu::format(printf, 2, 3)]] void append(std::string& out, const char* fmt, ...);
[[gnu::format(printf, 2, 3)]] void append_line(std::string& out, const char* fmt, ...);

/// `text` as the inside of a JSON string (quotes, backslashes and control characters escaped).
[[nodiscard]] std::string json_escape(std::string_view text);

/// The state as a few lines of text (no trailing newline).
[[nodiscard]] std::string state_text(const tau_msg_RobotState& s);
/// The state as one JSON object (no newline); a number that is not finite is null.
[[nodiscard]] std::string state_json(const tau_msg_RobotState& s);

/// "#12 stream_ended  mode=stopping  stop=2  client=7  seq=42  code=0x00000001  text" (the
/// number, kind and mode names; the stop category when the event names one (not STOP_NONE);
/// client, seq, code and text only when not zero / empty).
[[nodiscard]] std::string event_text(const tau_msg_Event& e);
[[nodiscard]] std::string event_json(const tau_msg_Event& e);

/// "mode=fault  fault=0x02018611 node=2 (event #805)  node 2: ...  owner=-  last event #885"
/// (fault and owner only when set).
[[nodiscard]] std::string status_text(const tau_msg_Status& s);
[[nodiscard]] std::string status_json(const tau_msg_Status& s);

/// The record file's header row and one row per state (no newline).
[[nodiscard]] std::string record_header();
[[nodiscard]] std::string record_row(const tau_msg_RobotState& s);
/// record --diagnostics: the header and one row of a diagnostics sample.
[[nodiscard]] std::string diagnostics_header();
[[nodiscard]] std::string diagnostics_row(const tau_msg_Diagnostics& d);

/// Watches the events' `number` (increasing, no gaps): a gap means events were lost.
class EventGaps {
 public:
  struct Seen {
    std::uint64_t lost = 0;  ///< events missing right before this one
    bool restarted = false;  ///< numbering went back (a restarted controller)
  };
  /// Notes event `number`; the first one seen has no gap.
  Seen see(std::uint64_t number) noexcept;
  [[nodiscard]] std::uint64_t lost_total() const noexcept { return lost_total_; }

 private:
  std::optional<std::uint64_t> last_;
  std::uint64_t lost_total_ = 0;
};

}  // namespace tau::cell
