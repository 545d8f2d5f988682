// tau-cell: the cell controller's command line over DDS (tau/command, tau/command_reply,
// tau/state): enable, move, stop, reset, disable the robot and read its state.
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "tau/dds/dds.hpp"

namespace {

constexpr const char* kHelp = R"(usage: tau-cell [options] COMMAND [ARGS]

Commands a TAU controller over DDS and prints its answers.

commands:
  enable              bring the drives to Operation enabled and hold
  disable             controlled stop, then drives disabled
  stop                controlled stop on the path, stay enabled
  reset               fault reset (then `enable` again)
  move X Y Z          straight-line TCP move to (X, Y, Z) [m, world frame]
  state               print the robot's state (--count N samples)
  wait MODE           wait until the robot is in MODE: disabled, enabling, holding,
                      moving, stopping or fault

options:
  --wait              after enable/move/stop/disable/reset: wait until the robot is at rest
                      (holding, or disabled after disable/reset); a fault on the way fails
  --speed V           move: path speed [m/s] (default: the controller's)
  --accel A           move: path acceleration [m/s^2] (default: the controller's)
  --count N           state: print N samples (default 1)
  --timeout S         give up after S seconds (default 10)
  --domain N          DDS domain (default 0)
  --robot-id N        robot to address (default 1)
  --prefix P          topic prefix (default tau)
  --json              print JSON instead of text
  -h, --help          this text

exit status: 0 done; 1 DDS error; 2 bad usage; 3 command rejected (reason printed);
4 timeout (no controller, no reply, or the wait expired); 5 the robot faulted.
)";

constexpr const char* kModes[] = {"disabled", "enabling", "holding", "moving", "stopping", "fault"};

[[noreturn]] void usage(const std::string& what) {
  std::cerr << "tau-cell: " << what << " (see --help)\n";
  std::exit(2);
}

double number(const std::string& what, const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) {
    usage(what + " must be a finite number, not '" + text + "'");
  }
  return v;
}

long integer(const std::string& what, const std::string& text, long lo, long hi) {
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || end != text.c_str() + text.size() || v < lo || v > hi) {
    usage(what + " must be an integer " + std::to_string(lo) + ".." + std::to_string(hi) +
          ", not '" + text + "'");
  }
  return v;
}

void print_state(const tau_msg_RobotState& s, bool json) {
  const char* mode = static_cast<unsigned>(s.mode) < 6 ? kModes[s.mode] : "unknown";
  char buf[1024];
  if (json) {
    std::snprintf(buf, sizeof buf,
                  "{\"cycle\":%llu,\"mode\":\"%s\",\"tcp_command\":[%.9f,%.9f,%.9f],"
                  "\"tcp_actual\":[%.9f,%.9f,%.9f],\"joint_command\":[%.9f,%.9f,%.9f],"
                  "\"joint_actual\":[%.9f,%.9f,%.9f],\"drive_state\":[%u,%u,%u],"
                  "\"fault_code\":%u,\"fault_text\":\"%s\",\"overruns\":%llu,"
                  "\"max_latency_ns\":%lld,\"last_command_seq\":%llu}",
                  static_cast<unsigned long long>(s.cycle), mode, s.tcp_command_m[0],
                  s.tcp_command_m[1], s.tcp_command_m[2], s.tcp_actual_m[0], s.tcp_actual_m[1],
                  s.tcp_actual_m[2], s.joint_command_rad[0], s.joint_command_rad[1],
                  s.joint_command_rad[2], s.joint_actual_rad[0], s.joint_actual_rad[1],
                  s.joint_actual_rad[2], s.drive_state[0], s.drive_state[1], s.drive_state[2],
                  static_cast<unsigned>(s.fault_code), s.fault_text,
                  static_cast<unsigned long long>(s.overruns),
                  static_cast<long long>(s.max_latency_ns),
                  static_cast<unsigned long long>(s.last_command_seq));
  } else {
    std::snprintf(buf, sizeof buf,
                  "cycle %llu  mode %s\n"
                  "  tcp command  %12.6f %12.6f %12.6f m\n"
                  "  tcp actual   %12.6f %12.6f %12.6f m\n"
                  "  joints cmd   %12.6f %12.6f %12.6f rad\n"
                  "  joints act   %12.6f %12.6f %12.6f rad\n"
                  "  statusword   0x%04x 0x%04x 0x%04x\n"
                  "  fault        %s (0x%08x)\n"
                  "  loop         %llu overruns, max wake-up latency %lld us",
                  static_cast<unsigned long long>(s.cycle), mode, s.tcp_command_m[0],
                  s.tcp_command_m[1], s.tcp_command_m[2], s.tcp_actual_m[0], s.tcp_actual_m[1],
                  s.tcp_actual_m[2], s.joint_command_rad[0], s.joint_command_rad[1],
                  s.joint_command_rad[2], s.joint_actual_rad[0], s.joint_actual_rad[1],
                  s.joint_actual_rad[2], s.drive_state[0], s.drive_state[1], s.drive_state[2],
                  s.fault_code != 0 ? s.fault_text : "none", static_cast<unsigned>(s.fault_code),
                  static_cast<unsigned long long>(s.overruns),
                  static_cast<long long>(s.max_latency_ns / 1000));
  }
  std::cout << buf << "\n";
}

int mode_index(const std::string& name) {
  for (int i = 0; i < 6; ++i) {
    if (name == kModes[i]) return i;
  }
  usage("unknown mode '" + name + "' (disabled, enabling, holding, moving, stopping, fault)");
}

}  // namespace

int main(int argc, char** argv) {
  tau::dds::BridgeConfig config;
  double timeout_s = 10.0;
  bool wait = false, json = false;
  double speed = 0.0, accel = 0.0;
  long count = 1;
  std::vector<std::string> words;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(a + " needs a value");
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::cout << kHelp;
      return 0;
    } else if (a == "--wait") {
      wait = true;
    } else if (a == "--json") {
      json = true;
    } else if (a == "--speed") {
      speed = number("--speed", value());
    } else if (a == "--accel") {
      accel = number("--accel", value());
    } else if (a == "--count") {
      count = integer("--count", value(), 1, 1000000);
    } else if (a == "--timeout") {
      timeout_s = number("--timeout", value());
      if (timeout_s <= 0 || timeout_s > 3600) usage("--timeout must be 0 < S <= 3600");
    } else if (a == "--domain") {
      config.domain_id = static_cast<std::uint32_t>(integer("--domain", value(), 0, 232));
    } else if (a == "--robot-id") {
      config.robot_id = static_cast<std::uint32_t>(integer("--robot-id", value(), 0, 0xFFFFFFFFL));
    } else if (a == "--prefix") {
      config.topic_prefix = value();
    } else if (a.size() > 1 && a[0] == '-' && !(a.size() > 1 && (std::isdigit(a[1]) || a[1] == '.'))) {
      usage("unknown option '" + a + "'");
    } else {
      words.push_back(a);
    }
  }
  if (words.empty()) usage("no command given");
  const std::string cmd = words[0];
  const int timeout_ms = static_cast<int>(timeout_s * 1000.0);
  tau_msg_Command c{};
  int expect_at_rest = -1;  // mode to wait for with --wait
  if (cmd == "enable") {
    c.kind = tau_msg_COMMAND_ENABLE;
    expect_at_rest = 2;
  } else if (cmd == "disable") {
    c.kind = tau_msg_COMMAND_DISABLE;
    expect_at_rest = 0;
  } else if (cmd == "stop") {
    c.kind = tau_msg_COMMAND_STOP;
    expect_at_rest = 2;
  } else if (cmd == "reset") {
    c.kind = tau_msg_COMMAND_FAULT_RESET;
    expect_at_rest = 0;
  } else if (cmd == "move") {
    if (words.size() != 4) usage("move takes X Y Z [m]");
    c.kind = tau_msg_COMMAND_MOVE_TO;
    for (int i = 0; i < 3; ++i) c.target_m[i] = number("move coordinate", words[1 + i]);
    c.max_speed_m_s = speed;
    c.max_accel_m_s2 = accel;
    expect_at_rest = 2;
  } else if (cmd == "state" || cmd == "wait") {
    // handled below
  } else {
    usage("unknown command '" + cmd + "'");
  }
  if ((cmd == "state" && words.size() != 1) || (cmd == "wait" && words.size() != 2) ||
      (cmd != "move" && cmd != "wait" && words.size() != 1)) {
    usage(cmd + ": wrong number of arguments");
  }

  try {
    tau::dds::CellEndpoint cell(config);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    auto left_ms = [&] {
      return static_cast<int>(std::max<long long>(
          0, std::chrono::duration_cast<std::chrono::milliseconds>(deadline -
                                                                   std::chrono::steady_clock::now())
                 .count()));
    };
    if (!cell.wait_for_robot(timeout_ms)) {
      std::cerr << "tau-cell: no controller for robot " << config.robot_id << " on DDS domain "
                << config.domain_id << " within " << timeout_s << " s\n";
      return 4;
    }
    if (cmd == "state") {
      for (long i = 0; i < count; ++i) {
        const auto s = cell.next_state(left_ms());
        if (!s) {
          std::cerr << "tau-cell: no state sample within the timeout\n";
          return 4;
        }
        print_state(*s, json);
      }
      return 0;
    }
    if (cmd == "wait") {
      const int want = mode_index(words[1]);
      for (;;) {
        const auto s = cell.next_state(left_ms());
        if (!s) {
          std::cerr << "tau-cell: robot not " << words[1] << " within the timeout\n";
          return 4;
        }
        if (static_cast<int>(s->mode) == want) {
          print_state(*s, json);
          return 0;
        }
      }
    }
    const std::uint64_t seq = cell.send(c);
    const auto reply = cell.wait_reply(seq, left_ms());
    if (!reply) {
      std::cerr << "tau-cell: no reply to '" << cmd << "' within the timeout\n";
      return 4;
    }
    if (!reply->accepted) {
      std::cerr << "tau-cell: " << cmd << " rejected: " << reply->reason << "\n";
      return 3;
    }
    if (!json) std::cout << cmd << ": accepted\n";
    if (!wait) return 0;
    for (;;) {
      const auto s = cell.next_state(left_ms());
      if (!s) {
        std::cerr << "tau-cell: robot not at rest within the timeout\n";
        return 4;
      }
      if (s->last_command_seq < seq) continue;  // a sample from before the command
      if (s->mode == tau_msg_MODE_FAULT && c.kind != tau_msg_COMMAND_FAULT_RESET) {
        print_state(*s, json);
        std::cerr << "tau-cell: robot faulted: " << s->fault_text << "\n";
        return 5;
      }
      if (static_cast<int>(s->mode) == expect_at_rest) {
        print_state(*s, json);
        return 0;
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "tau-cell: " << e.what() << "\n";
    return 1;
  }
}
