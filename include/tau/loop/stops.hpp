#pragma once
// Stop categories (IEC 60204-1 §9.2.2, ISO 10218-1 §5.5): every stop the controller makes is one
// of three, and this file is the one place that says which. The table below maps each cause to
// its category, the categories it may be configured to ([stops] in the TOML) and why; the
// README's table "Stop categories" is this table in prose.
//   0  power removed at once: the loop sends Disable voltage to every drive, no path;
//   1  a controlled stop on the path (the configured stop limits), then power removed;
//   2  a controlled stop on the path, power kept: the robot holds where it stopped.
// Nothing here runs anything: the controller reads the category of a cause from its config.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace tau::loop {

enum class StopCategory : std::uint8_t { k0 = 0, k1 = 1, k2 = 2 };
/// Published where no stop applies (state, event): -1.
inline constexpr std::int16_t kNoStop = -1;  // the IDL's STOP_NONE (a short)

enum class StopCause : std::uint8_t {
  kDriveFault,      ///< a drive in CiA 402 Fault or its EMCY, NMT, boot-up or SDO fault
  kSto,             ///< a drive's safe torque off
  kHeartbeatLost,   ///< a drive's heartbeat
  kTpdoSilence,     ///< a drive's TPDO1 missing after SYNC (or the loop's feedback lost)
  kFollowingError,  ///< a drive's following error, or the loop's own window
  kBus,             ///< bus-off, repeated TX drops (an interface down is one)
  kLoopFault,       ///< the loop's own: enable timeout, no IK solution, a joint step, a drive
                    ///< that left Operation enabled
  kLinkLost,        ///< the cell client moving the robot went quiet
  kStaleStream,     ///< a stream starved or refused a point
  kOverrunBurst,    ///< too many late cycles ([supervision] overrun_burst)
  kDisable,         ///< the cell's DISABLE
  kStop,            ///< the cell's STOP (and CANCEL of the running move)
  kShutdown,        ///< SIGTERM / SIGINT: the service stops
};
inline constexpr std::size_t kStopCauseCount = 13;

/// One row of the table.
struct StopRule {
  StopCause cause;
  const char* key;        ///< its key in [stops]
  StopCategory category;  ///< the default
  std::uint8_t allowed;   ///< bit c set: category c may be configured
  const char* why;        ///< the reason for the default and the allowed set
};

inline constexpr std::uint8_t kOnly0 = 0b001;
inline constexpr std::uint8_t k1Or2 = 0b110;
inline constexpr std::uint8_t kAny = 0b111;

// The order is StopCause's.
inline constexpr std::array<StopRule, kStopCauseCount> kStopRules{{
    {StopCause::kDriveFault, "drive_fault", StopCategory::k0, kOnly0,
     "a drive in fault has no power stage the path could rely on"},
    {StopCause::kSto, "sto", StopCategory::k0, kOnly0,
     "safe torque off has removed the torque already"},
    {StopCause::kHeartbeatLost, "heartbeat_lost", StopCategory::k0, kOnly0,
     "a drive that is not heard from cannot be told to follow a path"},
    {StopCause::kTpdoSilence, "tpdo_silence", StopCategory::k0, kOnly0,
     "without feedback a path cannot be supervised"},
    {StopCause::kFollowingError, "following_error", StopCategory::k0, kOnly0,
     "an arm that does not follow its setpoint would not follow a stopping path either"},
    {StopCause::kBus, "bus", StopCategory::k0, kOnly0,
     "a bus that carries no frame carries no stopping path"},
    {StopCause::kLoopFault, "loop_fault", StopCategory::k0, kOnly0,
     "the loop's own setpoints or the drives' state cannot be trusted"},
    {StopCause::kLinkLost, "link_lost", StopCategory::k2, k1Or2,
     "the drives are sound: stop on the path; the cell decides whether power stays"},
    {StopCause::kStaleStream, "stale_stream", StopCategory::k2, k1Or2,
     "the drives are sound: brake on the path from the last setpoint"},
    {StopCause::kOverrunBurst, "overrun_burst", StopCategory::k1, kAny,
     "late cycles still reach the drives: stop on the path, then power off"},
    {StopCause::kDisable, "disable", StopCategory::k1, 0b010,
     "DISABLE asks for power off; a moving robot first stops on its path"},
    {StopCause::kStop, "stop", StopCategory::k2, 0b100, "STOP asks for a stop that holds"},
    {StopCause::kShutdown, "shutdown", StopCategory::k1, 0b010,
     "the service ends: stop on the path, then power off before it exits"},
}};

[[nodiscard]] constexpr bool rules_in_cause_order() noexcept {
  for (std::size_t i = 0; i < kStopRules.size(); ++i) {
    if (static_cast<std::size_t>(kStopRules[i].cause) != i) return false;
  }
  return static_cast<std::size_t>(StopCause::kShutdown) + 1 == kStopCauseCount;
}
static_assert(rules_in_cause_order(), "kStopRules must list every StopCause in its order");
/// A default the table refuses itself would be a typo in it.
[[nodiscard]] constexpr bool defaults_allowed() noexcept {
  for (const StopRule& r : kStopRules) {
    if ((r.allowed >> static_cast<unsigned>(r.category) & 1U) == 0) return false;
  }
  return true;
}
static_assert(defaults_allowed(), "every default category must be one its cause allows");

[[nodiscard]] constexpr const StopRule& stop_rule(StopCause cause) noexcept {
  return kStopRules[static_cast<std::size_t>(cause)];
}
[[nodiscard]] constexpr bool stop_allowed(StopCause cause, StopCategory category) noexcept {
  return (stop_rule(cause).allowed >> static_cast<unsigned>(category) & 1U) != 0;
}

/// The category of each cause in effect: the table's defaults, or the configuration's.
struct StopCategories {
  std::array<StopCategory, kStopCauseCount> of = [] {
    std::array<StopCategory, kStopCauseCount> a{};
    for (const StopRule& r : kStopRules) a[static_cast<std::size_t>(r.cause)] = r.category;
    return a;
  }();
  [[nodiscard]] StopCategory operator[](StopCause cause) const noexcept {
    return of[static_cast<std::size_t>(cause)];
  }
  void set(StopCause cause, StopCategory category) noexcept {
    of[static_cast<std::size_t>(cause)] = category;
  }
};

/// "0", "1 or 2", "0, 1 or 2": the categories of an `allowed` mask.
[[nodiscard]] std::string allowed_categories(std::uint8_t allowed);
/// The cause whose [stops] key is `key`; false if none is.
[[nodiscard]] bool find_stop_cause(std::string_view key, StopCause& out) noexcept;
/// Throws std::invalid_argument naming the first cause set to a category it may not have, and
/// the categories it may have, e.g. "[stops] drive_fault = 2: must be 0 (a drive in fault ...)".
void validate(const StopCategories& stops);

}  // namespace tau::loop
