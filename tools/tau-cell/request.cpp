#include "tau-cell/request.hpp"

#include <limits>
#include <numbers>

#include "tau/cli/args.hpp"
#include "tau/dds/names.hpp"

namespace tau::cell {
namespace {

// The version the help names is the IDL's (a new one fails here until the text says it).
static_assert(tau_msg_PROTOCOL_VERSION == 4, "kHelp names protocol version 4");
constexpr const char* kHelp = R"(usage: tau-cell [options] COMMAND [ARGS]

Commands a TAU controller over DDS (protocol version 4) and prints its answers.

commands:
  enable              bring the drives to Operation enabled and hold
  disable             controlled stop, then drives disabled
  stop                controlled stop, move queue cleared, stay enabled
  reset               fault reset, answered once the outcome is known (then `enable` again)
  move X Y Z          straight-line TCP move to (X, Y, Z) [m, world frame]; queued behind a
                      running move of the same client
  move-joints T1 T2 T3
                      joint-space move to (T1, T2, T3) [rad]
  jog VX VY VZ        jog the TCP at (VX, VY, VZ) [m/s]: repeats the jog every 50 ms for --for
                      seconds, each with a 0.2 s timeout, so the robot brakes at most 0.2 s
                      after tau-cell stops repeating it (end of --for, Ctrl-C, a crash)
  override F          speed override F in 0..1, applied on the fly
  cancel SEQ          cancel move SEQ (running: controlled stop, then the queue goes on); SEQ
                      is printed by `move`. Only the move's client may cancel it: give both
                      tau-cells the same --client-id (and the move --wait, so that it runs)
  stream FILE.csv     stream a TCP path at its times (50..250 points a second): header line
                      `t,x,y,z`, then a point a line, t [s] strictly increasing, x y z [m]; '#'
                      starts a comment. The file is checked first (file:line of a bad line).
                      The first point must be the TCP (see --from-here). Ends with a
                      STREAM_STOP, waits until the robot holds and prints why the stream ended.
  state               print the robot's state (--count N samples)
  status              print the robot's current situation at once: mode, the latched fault
                      (code, node, text, its event number) and who moves the robot (the
                      latched status topic: what a late joiner needs, whatever events it missed)
  wait MODE           wait until the robot is in MODE: disabled, enabling, holding, moving,
                      stopping, fault, jogging or streaming (in a shell, in a state sample
                      that shows the session's last accepted command taken)
  watch               live view (10 Hz) of the state, the diagnostics and the last 5 events;
                      with --json one JSON line per state sample instead
  record FILE.csv     write every state sample to FILE.csv: stamp_ns, cycle, mode, TCP
                      command and actual, joint command and actual, fault_code
  events              print the robot's events as they arrive; says how many were lost
  zero CONTROLLER.toml
                      commissioning (README "Homing and zero offsets"): with the robot at rest
                      (disabled or holding) in its reference pose (--pose-deg, default the
                      design's home pose 0, 0, 0), read the arms' positions (10 state samples),
                      compute the [drives] zero_offset_counts that make them read as that pose
                      and write them into CONTROLLER.toml, the file tau-controller runs with
                      (only that line changes; comments stay). Refused, nothing written, when
                      the robot may move, a drive has no valid position, the pose would be
                      refused at ENABLE or the file cannot be edited safely. Restart
                      tau-controller to use the new offsets
  dump                write the controller's flight recorder (every cycle of the last
                      [recorder] seconds, README "Flight recorder") to a CSV file now, and print
                      the file's path on the controller's host; busy while one is being written
  shell               read commands from stdin, one a line (a tau-cell command line without
                      the connection options --domain, --robot-id, --prefix, --security,
                      --identity, --client-id, which the shell line sets), and run them in one
                      DDS session: the controller is found once, every command has the same
                      client id. After each command a line `= N` with its exit status; '#'
                      starts a comment; ends at the end of input (exit 0) or Ctrl-C (130).
                      For programs that drive a cell (tools/run-cell)

options:
  --wait              enable, disable, stop, reset, move, move-joints, jog: then wait until the
                      robot is at rest (holding; disabled after disable and reset). A fault on
                      the way fails (exit 5), so does a move stopped before its goal (exit 3)
  --speed V           move: path speed [m/s]; move-joints: joint speed [rad/s]
                      (default: the controller's)
  --accel A           move: path acceleration [m/s^2]; move-joints: [rad/s^2]
                      (default: the controller's)
  --for S             jog: how long to jog [s] (default 1)
  --from-here         stream: shift the whole path so that its first point is the TCP's
                      current command
  --force             record: overwrite FILE.csv (and DIAG.csv) if it exists (otherwise refused)
  --diagnostics DIAG.csv
                      record: also write every diagnostics sample (one a second) to DIAG.csv:
                      stamp_ns, cycles, latency and compute p50/p99/max [ns], overruns, CAN
                      frame counters, bus load [%], DDS counters, EMCY count per drive
  --pose-deg T1,T2,T3 zero: the reference pose's joint angles [deg] (default 0,0,0)
  --dry-run           zero: print the offsets, write nothing
  --count N           state: print N samples (default 1)
  --repeat N          enable, disable, stop, reset, move, move-joints, override, cancel: send
                      the command N times back to back without waiting (a load test of the
                      cell link), then collect every reply and print how many were accepted,
                      busy, rejected and unanswered; exit 0 when every one was answered
                      (--json adds this client's id and the last accepted seq: once that
                      move's move_done or move_cancelled event came, every accepted one ended)
  --timeout S         give up after S seconds (default 10): waiting for the controller, a
                      reply, a mode. --wait (and the end of a stream) lasts while the robot
                      makes progress toward its goal (closer to it, the mode changing, a stop
                      braking) and gives up after S seconds without progress, saying what
                      stopped (the state, the loop, or the path). watch, record, events: run S
                      seconds (default: until Ctrl-C)
  --client-id N       this client's id, 1..4294967295 (default: one from the process id and
                      the clock); `cancel` needs the client id of the move's tau-cell
  --domain N          DDS domain (default 0)
  --robot-id N        robot to address (default 1)
  --prefix P          topic prefix (default tau)
  --security DIR      DDS Security with the files of tools/dds-certs in DIR (ca.pem,
                      governance.p7s, NAME.pem, NAME.key, NAME.permissions.p7s), like the
                      controller's [dds] security = true, security_dir = DIR
  --identity NAME     with --security: whose certificate and permissions (default cell);
                      state, status, wait, watch, record and events send nothing and need only the
                      permissions of `monitor`
  --json              print JSON, one object a line, instead of text (not with record)
  -h, --help          this text

An option given with a command it does not apply to is a usage error.

Link supervision: while the robot moves on tau-cell's command, tau-cell must be heard from at
least every link timeout of the controller (default 1 s) or the robot stops; every wait of
tau-cell heartbeats every 50 ms. A move or move-joints without --wait returns right after the
reply, and then nobody heartbeats: the robot stops after the link timeout. Use --wait for the
whole move; that the robot stops when its client goes away is intended. Ctrl-C while a motion
of this client runs sends a STOP.

exit status: 0 done (watch, record, events: at --timeout or Ctrl-C); 1 DDS or file error;
2 bad usage or a bad stream file; 3 command rejected (reason printed; "busy: <reason>" when the
controller was only busy: retry), or the motion ended before its goal (--wait, jog, stream);
4 timeout (no controller, no reply, or the wait expired); 5 the robot faulted;
130 interrupted by Ctrl-C while waiting.
)";

const std::vector<std::string> kWaitCommands = {"enable", "disable",     "stop", "reset",
                                                "move",   "move-joints", "jog"};

void fill_xyz(const tau::cli::Parsed& args, const char* const (&names)[3], double (&out)[3]) {
  for (std::size_t i = 0; i < 3; ++i) out[i] = tau::cli::parse_number(names[i], args.positional[i]);
}

/// The options checked after parsing, as given: --security and --identity (they become
/// Options::config.security), --pose-deg (Request::zero_pose_rad).
struct TextArgs {
  std::optional<std::string> dir;
  std::optional<std::string> identity;
  std::optional<std::string> pose_deg;  ///< zero --pose-deg, parsed by fill_observer()
};

void declare_commands(tau::cli::Parser& p) {
  p.command("enable", "", 0, "enable")
      .command("disable", "", 0, "disable")
      .command("stop", "", 0, "stop")
      .command("reset", "", 0, "fault reset")
      .command("move", "X Y Z", 3, "straight-line TCP move")
      .command("move-joints", "T1 T2 T3", 3, "joint-space move")
      .command("jog", "VX VY VZ", 3, "jog the TCP")
      .command("override", "F", 1, "speed override")
      .command("cancel", "SEQ", 1, "cancel a move")
      .command("stream", "FILE.csv", 1, "stream a TCP path")
      .command("state", "", 0, "print the state")
      .command("status", "", 0, "print the current mode, fault and motion owner")
      .command("wait", "MODE", 1, "wait for a mode")
      .command("watch", "", 0, "live view")
      .command("record", "FILE.csv", 1, "record the state")
      .command("events", "", 0, "print the events")
      .command("shell", "", 0, "commands from stdin")
      .command("zero", "CONTROLLER.toml", 1, "zero offsets at a reference pose")
      .command("dump", "", 0, "write the flight recorder to a file");
}

/// Every option, bound to its field of `o` (or of `security`), and the commands it applies to.
void declare_options(tau::cli::Parser& p, Options& o, TextArgs& security) {
  p.flag("--wait", o.wait).only_for(kWaitCommands);
  p.flag("--json", o.json)
      .only_for({"enable", "disable", "stop", "reset", "move", "move-joints", "jog", "override",
                 "cancel", "stream", "state", "status", "wait", "watch", "events", "dump"});
  p.flag("--from-here", o.from_here).only_for({"stream"});
  p.flag("--force", o.force).only_for({"record"});
  p.flag("--dry-run", o.dry_run).only_for({"zero"});
  p.string("--pose-deg", "T1,T2,T3", security.pose_deg).only_for({"zero"});
  p.string("--diagnostics", "DIAG.csv", o.diagnostics_file).only_for({"record"});
  p.number("--speed", "V", o.speed, {}, 0.0).only_for({"move", "move-joints"});
  p.number("--accel", "A", o.accel, {}, 0.0).only_for({"move", "move-joints"});
  p.number("--for", "S", o.jog_for_s, {}, 0.0, 600.0).only_for({"jog"});
  p.integer("--count", "N", o.count, 1, 1000000).only_for({"state"});
  p.integer("--repeat", "N", o.repeat, 1, 100000)
      .only_for(
          {"enable", "disable", "stop", "reset", "move", "move-joints", "override", "cancel"});
  p.number("--timeout", "S", o.timeout_s);
  p.integer("--client-id", "N", o.config.client_id, 1, 0xFFFFFFFFLL);
  p.integer("--domain", "N", o.config.domain_id, 0, 232);
  p.integer("--robot-id", "N", o.config.robot_id, 0, 0xFFFFFFFFLL);
  p.string("--prefix", "P", o.config.topic_prefix);
  p.string("--security", "DIR", security.dir);
  p.string("--identity", "NAME", security.identity);
}

/// The checks across options, then --security and --identity into o.config.security.
void check_options(Options& o, const TextArgs& security) {
  if (o.timeout_s && !(*o.timeout_s > 0 && *o.timeout_s <= 3600)) {
    throw tau::cli::UsageError("--timeout must be 0 < S <= 3600");
  }
  if (o.repeat > 1 && o.wait) throw tau::cli::UsageError("--repeat and --wait exclude each other");
  if (!(o.jog_for_s > 0)) throw tau::cli::UsageError("--for must be 0 < S <= 600");
  if (o.config.topic_prefix.empty()) throw tau::cli::UsageError("--prefix must not be empty");
  if (security.identity && !security.dir) {
    throw tau::cli::UsageError("--identity needs --security DIR");
  }
  if (security.dir) {
    if (security.dir->empty()) throw tau::cli::UsageError("--security needs a directory");
    o.config.security.enabled = true;
    o.config.security.dir = *security.dir;
    o.config.security.identity = security.identity.value_or("cell");
    try {
      (void)tau::dds::security_files(o.config.security);
    } catch (const tau::dds::DdsError& e) {
      throw tau::cli::UsageError(std::string("--identity: ") + e.what());
    }
  }
}

/// The verbs that send no command (stream sends setpoints, shell its lines' commands).
void fill_observer(Request& r, const tau::cli::Parsed& args_in) {
  const std::string& cmd = r.cmd;
  if (cmd == "stream") {
    r.verb = Verb::kStream;
    r.file = args_in.positional[0];
  } else if (cmd == "state") {
    r.verb = Verb::kState;
  } else if (cmd == "status") {
    r.verb = Verb::kStatus;
  } else if (cmd == "wait") {
    r.verb = Verb::kWait;
    const std::optional<std::int32_t> mode = tau::dds::mode_from_name(args_in.positional[0]);
    if (!mode) {
      throw tau::cli::UsageError("unknown mode '" + args_in.positional[0] + "' (" +
                                 tau::dds::mode_names() + ")");
    }
    r.wait_for = *mode;
  } else if (cmd == "watch") {
    r.verb = Verb::kWatch;
  } else if (cmd == "record") {
    r.verb = Verb::kRecord;
    r.file = args_in.positional[0];
  } else if (cmd == "events") {
    r.verb = Verb::kEvents;
  } else if (cmd == "shell") {
    r.verb = Verb::kShell;
  } else if (cmd == "zero") {
    r.verb = Verb::kZero;
    r.file = args_in.positional[0];
  }
}

/// zero --pose-deg "T1,T2,T3" [deg] -> Request::zero_pose_rad.
std::array<double, 3> parse_pose_deg(const std::string& text) {
  std::array<double, 3> rad{};
  std::size_t start = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    const std::size_t comma = text.find(',', start);
    if ((i < 2) != (comma != std::string::npos)) {
      throw tau::cli::UsageError("--pose-deg needs three angles T1,T2,T3 [deg]");
    }
    const std::string word = text.substr(start, i < 2 ? comma - start : std::string::npos);
    rad[i] = tau::cli::parse_number("--pose-deg", word, -360.0, 360.0) * std::numbers::pi / 180.0;
    start = comma + 1;
  }
  return rad;
}

/// The verb of r.cmd and, for the verbs that send one, the command with its arguments.
void fill_command(Request& r, const tau::cli::Parsed& args_in) {
  const Options& o = r.options;
  tau_msg_Command& c = r.command;
  const std::string& cmd = r.cmd;
  auto sends = [&](Verb verb, std::int32_t kind, std::optional<std::int32_t> at_rest) {
    r.verb = verb;
    r.sends_command = true;
    c.kind = kind;
    r.at_rest = at_rest;
  };
  if (cmd == "enable") {
    sends(Verb::kEnable, tau_msg_COMMAND_ENABLE, tau_msg_MODE_HOLDING);
  } else if (cmd == "disable") {
    sends(Verb::kDisable, tau_msg_COMMAND_DISABLE, tau_msg_MODE_DISABLED);
  } else if (cmd == "stop") {
    sends(Verb::kStop, tau_msg_COMMAND_STOP, tau_msg_MODE_HOLDING);
  } else if (cmd == "reset") {
    sends(Verb::kReset, tau_msg_COMMAND_FAULT_RESET, tau_msg_MODE_DISABLED);
  } else if (cmd == "move") {
    sends(Verb::kMove, tau_msg_COMMAND_MOVE_TO, tau_msg_MODE_HOLDING);
    fill_xyz(args_in, {"move X", "move Y", "move Z"}, c.target);
    c.max_speed = o.speed;
    c.max_accel = o.accel;
  } else if (cmd == "move-joints") {
    sends(Verb::kMoveJoints, tau_msg_COMMAND_MOVE_JOINTS, tau_msg_MODE_HOLDING);
    fill_xyz(args_in, {"move-joints T1", "move-joints T2", "move-joints T3"}, c.target);
    c.max_speed = o.speed;
    c.max_accel = o.accel;
  } else if (cmd == "jog") {
    sends(Verb::kJog, tau_msg_COMMAND_JOG, tau_msg_MODE_HOLDING);
    fill_xyz(args_in, {"jog VX", "jog VY", "jog VZ"}, c.target);
    c.timeout_s = kJogTimeoutS;
  } else if (cmd == "override") {
    sends(Verb::kOverride, tau_msg_COMMAND_SET_OVERRIDE, std::nullopt);
    c.fraction = tau::cli::parse_number("override F", args_in.positional[0], 0.0, 1.0);
  } else if (cmd == "dump") {
    sends(Verb::kDump, tau_msg_COMMAND_DUMP, std::nullopt);
  } else if (cmd == "cancel") {
    sends(Verb::kCancel, tau_msg_COMMAND_CANCEL, std::nullopt);
    c.ref_seq = static_cast<std::uint64_t>(tau::cli::parse_integer(
        "cancel SEQ", args_in.positional[0], 1, std::numeric_limits<long long>::max()));
  } else {
    fill_observer(r, args_in);
  }
}

}  // namespace

const char* help_text() noexcept {
  return kHelp;
}

bool observes_only(Verb verb) noexcept {
  return verb == Verb::kWatch || verb == Verb::kRecord || verb == Verb::kEvents;
}

bool sends_nothing(Verb verb) noexcept {
  return observes_only(verb) || verb == Verb::kState || verb == Verb::kStatus ||
         verb == Verb::kWait || verb == Verb::kZero;
}

std::optional<double> run_time_s(const Request& r) {
  if (r.options.timeout_s) return r.options.timeout_s;
  if (observes_only(r.verb)) return std::nullopt;
  return kDefaultTimeoutS;
}

Request parse_request(const std::vector<std::string>& args) {
  Request r;
  TextArgs security;
  tau::cli::Parser p("tau-cell");
  p.set_help(kHelp);
  declare_commands(p);
  declare_options(p, r.options, security);

  const tau::cli::Parsed args_in = p.parse(args);
  if (args_in.help) {
    r.help = true;
    r.cmd = args_in.command;
    return r;
  }
  check_options(r.options, security);
  r.cmd = args_in.command;
  fill_command(r, args_in);
  if (security.pose_deg) r.zero_pose_rad = parse_pose_deg(*security.pose_deg);
  if (r.verb == Verb::kZero && r.file.empty()) {
    throw tau::cli::UsageError("zero: CONTROLLER.toml must not be empty");
  }
  if ((r.verb == Verb::kStream || r.verb == Verb::kRecord) && r.file.empty()) {
    throw tau::cli::UsageError(r.cmd + ": FILE.csv must not be empty");
  }
  if (r.options.diagnostics_file &&
      (r.options.diagnostics_file->empty() || *r.options.diagnostics_file == r.file)) {
    throw tau::cli::UsageError("record: --diagnostics needs a file name other than FILE.csv");
  }
  return r;
}

}  // namespace tau::cell
