// tau-fake-drive: simulates CiA 402 servo drives (CSP, SYNC-driven) on a SocketCAN interface.
#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <exception>
#include <string>
#include <string_view>
#include <vector>

#include "tau/fake/control.hpp"
#include "tau/fake/runner.hpp"

namespace {

constexpr const char* kUsage =
    "usage: tau-fake-drive --interface IFACE --nodes LIST [options]\n"
    "\n"
    "Simulates CANopen CiA 402 servo drives (cyclic synchronous position, mode 8) on a\n"
    "SocketCAN interface: boot-up, heartbeat, NMT, SDO server (expedited), SYNC-driven PDOs\n"
    "(RPDO1 = 0x6040 + 0x607A, TPDO1 = 0x6041 + 0x6064, TPDO2 = 0x606C + 0x60F4), the CiA 402\n"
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

[[noreturn]] void die(const std::string& message) {
  std::fprintf(stderr, "tau-fake-drive: %s\n", message.c_str());
  std::exit(2);
}

template <typename T>
T parse_int(std::string_view option, std::string_view text, T min, T max) {
  long long v = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc{} || ptr != text.data() + text.size() || v < static_cast<long long>(min) ||
      v > static_cast<long long>(max)) {
    die(std::string(option) + ": '" + std::string(text) + "' is not an integer in " +
        std::to_string(min) + ".." + std::to_string(max));
  }
  return static_cast<T>(v);
}

double parse_double(std::string_view option, std::string_view text, double min, double max) {
  const std::string s(text);
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || errno != 0 || !std::isfinite(v) || v < min ||
      v > max) {
    char range[64];
    std::snprintf(range, sizeof range, "%g..%g", min, max);
    die(std::string(option) + ": '" + s + "' is not a number in " + range);
  }
  return v;
}

std::vector<std::uint8_t> parse_nodes(std::string_view text) {
  std::vector<std::uint8_t> nodes;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = std::min(text.find(',', pos), text.size());
    const std::string_view item = text.substr(pos, comma - pos);
    if (item.empty()) {
      die("--nodes: empty entry in '" + std::string(text) + "' (expected e.g. 1,2,3 or 1-3)");
    }
    const std::size_t dash = item.find('-');
    if (dash == std::string_view::npos) {
      nodes.push_back(parse_int<std::uint8_t>("--nodes", item, 1, 127));
    } else {
      const auto a = parse_int<std::uint8_t>("--nodes", item.substr(0, dash), 1, 127);
      const auto b = parse_int<std::uint8_t>("--nodes", item.substr(dash + 1), 1, 127);
      if (b < a) die("--nodes: range '" + std::string(item) + "' is backwards");
      for (unsigned n = a; n <= b; ++n) nodes.push_back(static_cast<std::uint8_t>(n));
    }
    pos = comma + 1;
  }
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (nodes[i] == nodes[j]) die("--nodes: node " + std::to_string(nodes[i]) + " given twice");
    }
  }
  return nodes;
}

Scheduled parse_inject(std::string_view text) {
  Scheduled s;
  std::string_view cmd = text;
  if (!cmd.empty() && cmd[0] == '@') {
    const std::size_t space = cmd.find(' ');
    if (space == std::string_view::npos) {
      die("--inject: '" + std::string(text) + "': expected '@SECONDS COMMAND'");
    }
    s.at_s = parse_double("--inject", cmd.substr(1, space - 1), 0.0, 86400.0);
    cmd = cmd.substr(space + 1);
  }
  try {
    (void)tau::fake::parse_control_command(cmd);
  } catch (const std::exception& e) {
    die("--inject: '" + std::string(cmd) + "': " + e.what());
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

}  // namespace

int main(int argc, char** argv) {
  std::string interface;
  std::vector<std::uint8_t> nodes;
  tau::fake::RunnerOptions options;
  std::vector<Scheduled> schedule;
  double duration_s = -1.0;

  const std::vector<std::string_view> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string_view a = args[i];
    auto value = [&]() -> std::string_view {
      if (i + 1 >= args.size()) die(std::string(a) + ": missing value (see --help)");
      return args[++i];
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      for (std::string_view line = tau::fake::control_help(); !line.empty();) {
        const std::size_t nl = line.find('\n');
        std::printf("  %.*s\n", static_cast<int>(nl), line.data());
        line.remove_prefix(nl + 1);
      }
      return 0;
    }
    if (a == "-i" || a == "--interface") {
      interface = std::string(value());
      if (interface.empty() || interface.size() >= 16) {
        die("--interface: '" + interface + "' is not an interface name");
      }
    } else if (a == "-n" || a == "--nodes") {
      nodes = parse_nodes(value());
    } else if (a == "--heartbeat-ms") {
      options.drive.heartbeat_period_ms = parse_int<std::uint16_t>(a, value(), 0, 65535);
    } else if (a == "--tpdo2-every") {
      options.drive.tpdo2_every_n_syncs = parse_int<std::uint8_t>(a, value(), 1, 240);
    } else if (a == "--fe-window") {
      options.drive.following_error_window_counts =
          parse_int<std::uint32_t>(a, value(), 0, 0xFFFFFFFFU);
    } else if (a == "--fe-timeout-ms") {
      options.drive.following_error_timeout_ms = parse_int<std::uint16_t>(a, value(), 0, 65535);
    } else if (a == "--abort-option") {
      options.drive.abort_connection_option = parse_int<std::int16_t>(a, value(), 0, 3);
    } else if (a == "--initial-position") {
      const std::string_view list = value();
      options.initial_positions_counts.clear();
      std::size_t pos = 0;
      while (pos <= list.size()) {
        const std::size_t comma = std::min(list.find(',', pos), list.size());
        options.initial_positions_counts.push_back(
            parse_int<std::int32_t>(a, list.substr(pos, comma - pos), INT32_MIN, INT32_MAX));
        pos = comma + 1;
      }
    } else if (a == "--boot-delay-ms") {
      options.drive.boot_delay_ns = parse_int<std::int64_t>(a, value(), 0, 600'000) * 1'000'000;
    } else if (a == "--gain") {
      options.drive.motor.position_gain_per_s = parse_double(a, value(), 1e-3, 1999.0);
    } else if (a == "--feedforward") {
      options.drive.motor.velocity_feedforward = parse_double(a, value(), 0.0, 1.0);
    } else if (a == "--max-velocity") {
      options.drive.motor.max_velocity_counts_per_s = parse_double(a, value(), 1.0, 1e12);
    } else if (a == "--max-accel") {
      options.drive.motor.max_acceleration_counts_per_s2 = parse_double(a, value(), 1.0, 1e15);
    } else if (a == "--target-log") {
      options.target_log_path = std::string(value());
    } else if (a == "--control") {
      options.control_socket_path = std::string(value());
    } else if (a == "--inject") {
      schedule.push_back(parse_inject(value()));
    } else if (a == "--duration") {
      duration_s = parse_double(a, value(), 0.0, 1e7);
    } else {
      die("unknown option '" + std::string(a) + "' (see --help)");
    }
  }
  if (interface.empty()) die("missing --interface (e.g. --interface vcan0)");
  if (nodes.empty()) die("missing --nodes (e.g. --nodes 1,2,3)");
  if (options.initial_positions_counts.size() == 1) {
    options.drive.initial_position_counts = options.initial_positions_counts[0];
    options.initial_positions_counts.clear();
  } else if (!options.initial_positions_counts.empty() &&
             options.initial_positions_counts.size() != nodes.size()) {
    die("--initial-position: " + std::to_string(options.initial_positions_counts.size()) +
        " values for " + std::to_string(nodes.size()) + " nodes (give one, or one per node)");
  }

  // Block the stop signals before the bus thread starts, so only sigtimedwait sees them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  try {
    tau::fake::DriveRunner bus(interface, nodes, options);
    bus.start();
    std::string list;
    for (std::uint8_t n : nodes) list += (list.empty() ? "" : ",") + std::to_string(n);
    std::fprintf(stderr, "tau-fake-drive: nodes %s on %s%s%s\n", list.c_str(), interface.c_str(),
                 options.control_socket_path.empty() ? "" : ", control socket ",
                 options.control_socket_path.c_str());
    std::stable_sort(schedule.begin(), schedule.end(),
                     [](const Scheduled& a, const Scheduled& b) { return a.at_s < b.at_s; });
    timespec t0{};
    ::clock_gettime(CLOCK_MONOTONIC, &t0);
    std::size_t next = 0;
    int signal_number = 0;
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
      if (sig > 0) {
        signal_number = sig;
        break;
      }
    }
    const bool failed = !bus.running() && signal_number == 0 && !(duration_s >= 0.0);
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
