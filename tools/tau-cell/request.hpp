#pragma once
// tau-cell's command line: the commands, which options each takes, and what a command line
// asks for (a Request). Pure: no DDS traffic, so tests/tools/tau_cell_test.cpp checks it.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "tau/dds/dds.hpp"

namespace tau::cell {

/// Exit statuses (kHelp documents them).
inline constexpr int kExitOk = 0;
inline constexpr int kExitDds = 1;       ///< DDS or file I/O error
inline constexpr int kExitUsage = 2;     ///< bad usage, a bad stream file included
inline constexpr int kExitRejected = 3;  ///< rejected, or the motion ended before its goal
inline constexpr int kExitTimeout = 4;
inline constexpr int kExitFault = 5;
inline constexpr int kExitInterrupted = 130;  ///< Ctrl-C while waiting (not watch/record/events)

/// The jog's repeat period and the timeout each repeated JOG carries: releasing = stopping.
inline constexpr int kJogRepeatMs = 50;
inline constexpr double kJogTimeoutS = 0.2;
/// Every waiting loop heartbeats at least this often (the link timeout is 1000 ms by default).
inline constexpr int kHeartbeatMs = 50;
/// A FAULT_RESET is answered once its outcome is known (up to ~1 s on the robot, plus the
/// reply route's discovery): its reply is awaited at least this long whatever --timeout says.
inline constexpr double kResetReplyMinS = 3.0;

enum class Verb {
  kEnable,
  kDisable,
  kStop,
  kReset,
  kMove,
  kMoveJoints,
  kJog,
  kOverride,
  kCancel,
  kStream,
  kState,
  kStatus,
  kWait,
  kWatch,
  kRecord,
  kEvents,
  kShell,
  kZero,
  kDump
};

/// The option values, as parsed.
struct Options {
  dds::BridgeConfig config;
  std::optional<double> timeout_s;  ///< --timeout (unset: kDefaultTimeoutS, or forever)
  bool wait = false;
  bool json = false;
  bool from_here = false;
  bool force = false;
  std::optional<std::string> diagnostics_file;  ///< record --diagnostics
  double speed = 0.0;  ///< 0 = the controller's default
  double accel = 0.0;
  long count = 1;
  long repeat = 1;  ///< --repeat: the command sent this many times back to back (a load test)
  double jog_for_s = 1.0;
  bool dry_run = false;  ///< zero: print, write nothing
};

inline constexpr double kDefaultTimeoutS = 10.0;

/// What one command line asks for.
struct Request {
  bool help = false;
  std::string cmd;  ///< the command word ("move-joints")
  Verb verb = Verb::kState;
  Options options;
  /// The command to send (kind and fields), for the verbs that send one.
  tau_msg_Command command{};
  bool sends_command = false;
  /// With --wait: the mode that means "at rest" after the command.
  std::optional<std::int32_t> at_rest;
  std::int32_t wait_for = 0;  ///< `wait MODE`
  std::string file;           ///< stream / record / zero (the controller's TOML)
  /// zero --pose-deg: the reference pose [rad] (default the design's home pose, 0, 0, 0)
  std::array<double, 3> zero_pose_rad{};
};

/// Parses the words after the program name. Throws tau::cli::UsageError with the message
/// tau-cell prints (unknown command, an option of another command, a bad value...). With
/// -h/--help it returns help = true and checks nothing else.
[[nodiscard]] Request parse_request(const std::vector<std::string>& args);

/// The --help text.
[[nodiscard]] const char* help_text() noexcept;

/// Seconds to give the waits: --timeout, else kDefaultTimeoutS; for watch, record and events
/// without --timeout nullopt (until Ctrl-C).
[[nodiscard]] std::optional<double> run_time_s(const Request& r);

/// True for the verbs that observe only (watch, record, events): their --timeout is how long
/// they run, and reaching it is success.
[[nodiscard]] bool observes_only(Verb verb) noexcept;

/// True for the verbs that send nothing (state, wait, watch, record, events): they run as a
/// DDS monitor (readers of state, event and diagnostics only), so the `monitor` identity of
/// tools/dds-certs is enough for them.
[[nodiscard]] bool sends_nothing(Verb verb) noexcept;

}  // namespace tau::cell
