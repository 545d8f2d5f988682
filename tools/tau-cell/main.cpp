// tau-cell: the cell controller's command line over DDS (tau/command, tau/command_reply,
// tau/state): enable, move, stop, reset, disable the robot and read its state.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "tau/cli/args.hpp"
#include "tau/dds/dds.hpp"
#include "tau/dds/names.hpp"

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

void print_state(const tau_msg_RobotState& s, bool json) {
  const char* mode = tau::dds::mode_name(s.mode);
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

struct Request {
  std::string cmd;
  tau_msg_Command command{};
  std::optional<tau_msg_RobotMode> at_rest;  // mode to wait for with --wait
  tau_msg_RobotMode wait_for = tau_msg_MODE_DISABLED;  // `wait MODE`
};

Request request_of(const tau::cli::Parsed& args, double speed, double accel) {
  Request r;
  r.cmd = args.command;
  tau_msg_Command& c = r.command;
  if (r.cmd == "enable") {
    c.kind = tau_msg_COMMAND_ENABLE;
    r.at_rest = tau_msg_MODE_HOLDING;
  } else if (r.cmd == "disable") {
    c.kind = tau_msg_COMMAND_DISABLE;
    r.at_rest = tau_msg_MODE_DISABLED;
  } else if (r.cmd == "stop") {
    c.kind = tau_msg_COMMAND_STOP;
    r.at_rest = tau_msg_MODE_HOLDING;
  } else if (r.cmd == "reset") {
    c.kind = tau_msg_COMMAND_FAULT_RESET;
    r.at_rest = tau_msg_MODE_DISABLED;
  } else if (r.cmd == "move") {
    c.kind = tau_msg_COMMAND_MOVE_TO;
    constexpr const char* kAxes[] = {"move X", "move Y", "move Z"};
    for (std::size_t i = 0; i < 3; ++i) {
      c.target_m[i] = tau::cli::parse_number(kAxes[i], args.positional[i]);
    }
    c.max_speed_m_s = speed;
    c.max_accel_m_s2 = accel;
    r.at_rest = tau_msg_MODE_HOLDING;
  } else if (r.cmd == "wait") {
    const std::optional<tau_msg_RobotMode> mode = tau::dds::mode_from_name(args.positional[0]);
    if (!mode) {
      throw tau::cli::UsageError("unknown mode '" + args.positional[0] + "' (" +
                                 tau::dds::mode_names() + ")");
    }
    r.wait_for = *mode;
  }
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  tau::dds::BridgeConfig config;
  double timeout_s = 10.0;
  bool wait = false, json = false;
  double speed = 0.0, accel = 0.0;
  long count = 1;
  tau::cli::Parser parser("tau-cell");
  parser.set_help(kHelp);
  parser.command("enable", "", 0, "enable")
      .command("disable", "", 0, "disable")
      .command("stop", "", 0, "stop")
      .command("reset", "", 0, "fault reset")
      .command("move", "X Y Z", 3, "straight-line TCP move")
      .command("state", "", 0, "print the state")
      .command("wait", "MODE", 1, "wait for a mode");
  parser.flag("--wait", wait);
  parser.flag("--json", json);
  parser.number("--speed", "V", speed);
  parser.number("--accel", "A", accel);
  parser.integer("--count", "N", count, 1, 1000000);
  parser.number("--timeout", "S", timeout_s);
  parser.integer("--domain", "N", config.domain_id, 0, 232);
  parser.integer("--robot-id", "N", config.robot_id, 0, 0xFFFFFFFFLL);
  parser.string("--prefix", "P", config.topic_prefix);
  Request req;
  try {
    const tau::cli::Parsed args = parser.parse(argc, argv);
    if (args.help) {
      std::cout << parser.help();
      return 0;
    }
    if (!(timeout_s > 0 && timeout_s <= 3600)) {
      throw tau::cli::UsageError("--timeout must be 0 < S <= 3600");
    }
    req = request_of(args, speed, accel);
  } catch (const tau::cli::UsageError& e) {
    return tau::cli::usage_error(parser.prog(), e);
  }
  const std::string& cmd = req.cmd;
  const tau_msg_Command& c = req.command;
  const int timeout_ms = static_cast<int>(timeout_s * 1000.0);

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
      for (;;) {
        const auto s = cell.next_state(left_ms());
        if (!s) {
          std::cerr << "tau-cell: robot not " << tau::dds::mode_name(req.wait_for)
                    << " within the timeout\n";
          return 4;
        }
        if (s->mode == req.wait_for) {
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
      if (req.at_rest && s->mode == *req.at_rest) {
        print_state(*s, json);
        return 0;
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "tau-cell: " << e.what() << "\n";
    return 1;
  }
}
