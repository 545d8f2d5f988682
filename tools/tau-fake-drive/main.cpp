// tau-fake-drive: simulates CiA 402 servo drives (CSP, SYNC-driven) on a SocketCAN interface.
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <exception>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "tau/cli/args.hpp"
#include "tau/fake/control.hpp"
#include "tau/fake/runner.hpp"

namespace {

constexpr const char* kUsage =
    "usage: tau-fake-drive --interface IFACE --nodes LIST [options]\n"
    "\n"
    "Simulates CANopen CiA 402 servo drives (cyclic synchronous position, mode 8) on a\n"
    "SocketCAN interface: boot-up, heartbeat, NMT, SDO server (expedited), SYNC-driven PDOs\n"
    "(default RPDO1 = 0x6040 + 0x607A, TPDO1 = 0x6041 + 0x6064, TPDO2 = 0x606C + 0x60F4; any\n"
    "valid mapping written by SDO is used), the CiA 402\n"
    "state machine, a motor model, following-error, heartbeat and SYNC supervision, and fault\n"
    "injection. Runs until SIGINT/SIGTERM (or --duration).\n"
    "\n"
    "required:\n"
    "  -i, --interface IFACE      CAN interface, e.g. vcan0\n"
    "  -n, --nodes LIST           node-IDs 1..127, e.g. 1,2,3 or 1-3\n"
    "\n"
    "drive defaults (the master usually configures these by SDO):\n"
    "  --heartbeat-ms MS          producer heartbeat 0x1017 (default 0 = off)\n"
    "  --tpdo2-every N            TPDO2 every N-th SYNC, 0x1801 sub2 (default 10)\n"
    "  --fe-window COUNTS         following-error window 0x6065 (default 100000)\n"
    "  --fe-timeout-ms MS         following-error time-out 0x6066 (default 10)\n"
    "  --abort-option N           0x6007: 0 none, 1 fault, 2 disable voltage, 3 quick stop "
    "(default 1)\n"
    "  --initial-position C[,C..] position actual at power-on, one value or one per node (default "
    "0)\n"
    "  --boot-delay-ms MS         delay from start to the boot-up message (default 0)\n"
    "  --stored-error [NODE:]CODE[,CODE..]\n"
    "                             errors stored at boot (EMCY codes, oldest first; no NODE =\n"
    "                             every node): in 0x1003, 0x1001 set, an EMCY after the boot-up,\n"
    "                             NMT Start refused until 0x1003:0 = 0 clears them; repeatable\n"
    "\n"
    "motor model (position loop + feed-forward, velocity and acceleration limits):\n"
    "  --gain PER_S               position-loop gain (default 100 /s)\n"
    "  --feedforward F            velocity feed-forward 0..1 (default 0.9)\n"
    "  --max-velocity C_PER_S     velocity limit (default 50000000 counts/s)\n"
    "  --max-accel C_PER_S2       acceleration limit (default 500000000 counts/s^2)\n"
    "\n"
    "test support:\n"
    "  --target-log FILE          CSV of every received target with its SYNC count\n"
    "  --control PATH             unix datagram control socket for run-time injection\n"
    "  --inject '[@SEC] COMMAND'  apply COMMAND at start (or SEC seconds after start); repeatable\n"
    "  --duration SEC             exit after SEC seconds\n"
    "  -h, --help                 this text\n"
    "\n"
    "control commands (control socket datagrams and --inject; the socket replies to a bound\n"
    "sender with 'ok ...' or 'error: ...'):\n";

struct Scheduled {
  double at_s = 0.0;
  std::string command;
};

using tau::cli::UsageError;

std::vector<std::uint8_t> parse_nodes(std::string_view text) {
  std::vector<std::uint8_t> nodes;
  for (const long long n : tau::cli::parse_integer_list("--nodes", text, 1, 127, true)) {
    const auto node = static_cast<std::uint8_t>(n);
    if (std::find(nodes.begin(), nodes.end(), node) != nodes.end()) {
      throw UsageError("--nodes: node " + std::to_string(node) + " given twice");
    }
    nodes.push_back(node);
  }
  return nodes;
}

Scheduled parse_inject(std::string_view text) {
  Scheduled s;
  std::string_view cmd = text;
  if (!cmd.empty() && cmd[0] == '@') {
    const std::size_t space = cmd.find(' ');
    if (space == std::string_view::npos) {
      throw UsageError("--inject: '" + std::string(text) + "': expected '@SECONDS COMMAND'");
    }
    s.at_s = tau::cli::parse_number("--inject", cmd.substr(1, space - 1), 0.0, 86400.0);
    cmd = cmd.substr(space + 1);
  }
  try {
    (void)tau::fake::parse_control_command(cmd);
  } catch (const std::exception& e) {
    throw UsageError("--inject: '" + std::string(cmd) + "': " + e.what());
  }
  s.command = std::string(cmd);
  return s;
}

double seconds_since(const timespec& t0) {
  timespec t{};
  ::clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<double>(t.tv_sec - t0.tv_sec) +
         static_cast<double>(t.tv_nsec - t0.tv_nsec) * 1e-9;
}

/// What the command line asks for.
struct Options {
  std::string interface;
  std::vector<std::uint8_t> nodes;
  tau::fake::RunnerOptions runner;
  std::vector<Scheduled> schedule;
  double duration_s = -1.0;  ///< < 0: until SIGINT/SIGTERM
  std::optional<long long> boot_delay_ms;
};

std::string help_text() {
  std::string help = kUsage;
  for (std::string_view line = tau::fake::control_help(); !line.empty();) {
    const std::size_t nl = line.find('\n');
    help += "  " + std::string(line.substr(0, nl)) + "\n";
    line.remove_prefix(nl + 1);
  }
  return help;
}

/// The options, bound to `o` (which must outlive the parse).
void add_options(tau::cli::Parser& parser, Options& o) {
  tau::fake::DriveSpec& drive = o.runner.drive;
  parser.option("-i, --interface", "IFACE", [&](std::string_view v) {
    o.interface = std::string(v);
    if (o.interface.empty() || o.interface.size() >= 16) {
      throw UsageError("--interface: '" + o.interface + "' is not an interface name");
    }
  });
  parser.option("-n, --nodes", "LIST", [&](std::string_view v) { o.nodes = parse_nodes(v); });
  parser.integer("--heartbeat-ms", "MS", drive.heartbeat_period_ms, 0, 65535);
  parser.integer("--tpdo2-every", "N", drive.tpdo2_every_n_syncs, 1, 240);
  parser.integer("--fe-window", "COUNTS", drive.following_error_window_counts, 0, 0xFFFFFFFFLL);
  parser.integer("--fe-timeout-ms", "MS", drive.following_error_timeout_ms, 0, 65535);
  parser.integer("--abort-option", "N", drive.abort_connection_option, 0, 3);
  parser.option("--initial-position", "C[,C..]", [&](std::string_view v) {
    o.runner.initial_positions_counts.clear();
    for (const long long c :
         tau::cli::parse_integer_list("--initial-position", v, INT32_MIN, INT32_MAX)) {
      o.runner.initial_positions_counts.push_back(static_cast<std::int32_t>(c));
    }
  });
  parser.integer("--boot-delay-ms", "MS", o.boot_delay_ms, 0, 600'000);
  parser
      .option("--stored-error", "[NODE:]CODE[,CODE..]",
              [&](std::string_view v) {
                try {
                  for (const tau::fake::StoredError& e : tau::fake::parse_stored_errors(v)) {
                    o.runner.stored_errors.push_back(e);
                  }
                } catch (const std::invalid_argument& e) {
                  throw UsageError(std::string("--stored-error: ") + e.what());
                }
              })
      .repeatable();
  parser.number("--gain", "PER_S", drive.motor.position_gain_per_s, {}, 1e-3, 1999.0);
  parser.number("--feedforward", "F", drive.motor.velocity_feedforward, {}, 0.0, 1.0);
  parser.number("--max-velocity", "C_PER_S", drive.motor.max_velocity_counts_per_s, {}, 1.0, 1e12);
  parser.number("--max-accel", "C_PER_S2", drive.motor.max_acceleration_counts_per_s2, {}, 1.0,
                1e15);
  parser.string("--target-log", "FILE", o.runner.target_log_path);
  parser.string("--control", "PATH", o.runner.control_socket_path);
  parser
      .option("--inject", "'[@SEC] COMMAND'",
              [&](std::string_view v) { o.schedule.push_back(parse_inject(v)); })
      .repeatable();
  parser.number("--duration", "SEC", o.duration_s, {}, 0.0, 1e7);
}

/// What the options say together (after the parse); throws UsageError.
void check(const tau::cli::Parsed& args, Options& o) {
  if (!args.positional.empty()) {
    throw UsageError("unexpected argument '" + args.positional.front() + "'");
  }
  tau::fake::DriveSpec& drive = o.runner.drive;
  if (o.boot_delay_ms) drive.boot_delay_ns = *o.boot_delay_ms * 1'000'000;
  if (o.interface.empty()) throw UsageError("missing --interface (e.g. --interface vcan0)");
  if (o.nodes.empty()) throw UsageError("missing --nodes (e.g. --nodes 1,2,3)");
  for (const tau::fake::StoredError& e : o.runner.stored_errors) {
    if (e.node != 0 && std::find(o.nodes.begin(), o.nodes.end(), e.node) == o.nodes.end()) {
      throw UsageError("--stored-error: node " + std::to_string(e.node) + " is not in --nodes");
    }
  }
  std::vector<std::int32_t>& initial = o.runner.initial_positions_counts;
  if (initial.size() == 1) {
    drive.initial_position_counts = initial[0];
    initial.clear();
  } else if (!initial.empty() && initial.size() != o.nodes.size()) {
    throw UsageError("--initial-position: " + std::to_string(initial.size()) + " values for " +
                     std::to_string(o.nodes.size()) + " nodes (give one, or one per node)");
  }
}

/// Runs the schedule until the duration ends, a stop signal comes or the bus loop stops.
/// Returns the signal (0 = none).
int serve(tau::fake::DriveRunner& bus, std::vector<Scheduled> schedule, double duration_s,
          const sigset_t& stop_signals) {
  std::stable_sort(schedule.begin(), schedule.end(),
                   [](const Scheduled& a, const Scheduled& b) { return a.at_s < b.at_s; });
  timespec t0{};
  ::clock_gettime(CLOCK_MONOTONIC, &t0);
  std::size_t next = 0;
  while (bus.running()) {
    const double now_s = seconds_since(t0);
    while (next < schedule.size() && schedule[next].at_s <= now_s) {
      std::fprintf(stderr, "tau-fake-drive: %s\n", bus.command(schedule[next].command).c_str());
      ++next;
    }
    if (duration_s >= 0.0 && now_s >= duration_s) break;
    double wait_s = 0.2;
    if (next < schedule.size()) wait_s = std::min(wait_s, schedule[next].at_s - now_s);
    if (duration_s >= 0.0) wait_s = std::min(wait_s, duration_s - now_s);
    wait_s = std::max(wait_s, 0.0);
    const timespec ts{static_cast<time_t>(wait_s),
                      static_cast<long>((wait_s - std::floor(wait_s)) * 1e9)};
    const int sig = sigtimedwait(&stop_signals, nullptr, &ts);
    if (sig > 0) return sig;
  }
  return 0;
}

int run(const Options& o) {
  // Block the stop signals before the bus thread starts, so only sigtimedwait sees them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  try {
    tau::fake::DriveRunner bus(o.interface, o.nodes, o.runner);
    bus.start();
    std::string list;
    for (std::uint8_t n : o.nodes) list += (list.empty() ? "" : ",") + std::to_string(n);
    std::fprintf(stderr, "tau-fake-drive: nodes %s on %s%s%s\n", list.c_str(), o.interface.c_str(),
                 o.runner.control_socket_path.empty() ? "" : ", control socket ",
                 o.runner.control_socket_path.c_str());
    const int signal_number = serve(bus, o.schedule, o.duration_s, stop_signals);
    const bool failed = !bus.running() && signal_number == 0 && !(o.duration_s >= 0.0);
    bus.stop();
    if (failed) {
      std::fprintf(stderr, "tau-fake-drive: the bus loop stopped on a socket error\n");
      return 1;
    }
    if (signal_number != 0) {
      std::fprintf(stderr, "tau-fake-drive: %s, stopped\n", strsignal(signal_number));
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tau-fake-drive: %s\n", e.what());
    return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  tau::cli::Parser parser("tau-fake-drive");
  parser.set_help(help_text());
  add_options(parser, options);
  try {
    const tau::cli::Parsed args = parser.parse(argc, argv);
    if (args.help) {
      std::fputs(parser.help().c_str(), stdout);
      return 0;
    }
    check(args, options);
  } catch (const UsageError& e) {
    return tau::cli::usage_error(parser.prog(), e);
  }
  return run(options);
}
