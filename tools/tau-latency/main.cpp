// tau-latency: command-to-motion latency of the controller, natively, against the DDS round
// trip on the same machine (issue 27). One run:
//   1. tau-controller's parts in this process on an in-memory CAN bus with the fake drives on
//      its other end (in_process_controller.hpp); a cell client in a process of its own
//      (tau-latency --role client) enables the robot and writes JOGs alternating in direction,
//      each after the robot came to rest, at a random phase of the loop's cycle. Each
//      command's latency: from just before its dds_write (CLOCK_MONOTONIC, in the client) to
//      the first RPDO1 whose target differs from the one before, as the fake drives' thread
//      took it (DriveRunner::targets(), CLOCK_MONOTONIC); the earliest over the drives.
//   2. The controller gone, the same number of DDS round trips of a tau_msg_Command with the
//      command topic's QoS between this process and a pong process (--role pong).
// Prints both distributions and the goal: command-to-motion p99 at most one loop period plus
// the DDS one-way p99, taken as half the round trip's p99.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "tau-latency/in_process_controller.hpp"
#include "tau-latency/latency.hpp"
#include "tau-latency/roles.hpp"
#include "tau/canopen/mem_bus.hpp"
#include "tau/cli/args.hpp"
#include "tau/service/config.hpp"

extern char** environ;

namespace {

using namespace tau::latency;

constexpr const char* kHelp = R"(usage: tau-latency [options]

Command-to-motion latency of the TAU controller, natively: tau-controller's loop, CANopen
master, middleware and DDS endpoint in this process on an in-memory CAN bus ("mem:latency")
with the fake drives on its other end; a cell client in another process writes JOG commands
(alternating in direction, each after the robot came to rest, at a random phase of the loop's
cycle). Each command's latency runs from just before the client's dds_write to the first RPDO1
whose target differs from the one before, as the fake drives received it. Then as many DDS
round trips between this process and another one (a tau_msg_Command, the command topic's QoS).
Prints p50, p99 and max of both and the goal: latency p99 <= loop period + DDS one-way p99
(half the round trip's p99).

options:
  -n, --count N         commands, and round trips (default 1000)
  -c, --config FILE     controller configuration (default: the built-in defaults, 1 kHz,
                        SCHED_FIFO 80 for the loop); [can] interface becomes mem:latency
                        unless it names a mem: bus
      --set SECTION.KEY=VALUE
                        overrides a key, as tau-controller --set (repeatable)
      --domain N        DDS domain, overrides [dds] domain
  -i, --interface NAME  CAN interface instead of mem:latency: a SocketCAN one (vcan0 in a
                        guest) with tau-fake-drive on it, whose --target-log FILE is then
                        given as --drives-log FILE
      --drives-log FILE the drives' RPDO1 record on SocketCAN (see --interface)
      --strict-supervision
                        keep the configuration's supervision; by default it is relaxed as
                        for the simulated cell (none of it is on the command's path):
                        can.drive_sync_supervision=false, can.tpdo_timeout_cycles=50,
                        can.drive_consumer_timeout_ms=3000,
                        drives.feedback_max_missed_syncs=10,
                        drives.heartbeat_timeout_ms=2000, loop.feedback_loss_cycles=50,
                        loop.overrun_burst=0
      --jog-speed M_S   JOG speed along world x [m/s] (default 0.02)
      --jog-timeout S   JOG timeout: it stops by itself after this [s] (default 0.01)
      --rest-periods N  before each JOG, once the robot is at rest, a random pause of N to
                        N+2 loop periods (default 2; more in a guest, whose loop runs late)
  -h, --help            this text

exit status: 0 when every command moved the drives (the goal is reported, not enforced),
1 when one did not or on an error, 2 on bad usage.
)";

// Supervision relaxed as for the simulated cell (tools/cell/sim-controller.toml), before the
// user's --set: on a shared machine that is not real-time, the drives' 1.5-period SYNC timeout
// and the master's TPDO timeout trip within seconds even with SCHED_FIFO. None of these is on
// the command's path; --strict-supervision keeps the configuration's.
constexpr const char* kRelaxedSupervision[] = {"can.drive_sync_supervision=false",
                                               "can.tpdo_timeout_cycles=50",
                                               "can.drive_consumer_timeout_ms=3000",
                                               "drives.feedback_max_missed_syncs=10",
                                               "drives.heartbeat_timeout_ms=2000",
                                               "loop.feedback_loss_cycles=50",
                                               "loop.overrun_burst=0"};

struct Options {
  int count = 1000;
  std::optional<std::string> config_path;
  std::vector<std::string> overrides;
  std::optional<std::uint32_t> domain;
  std::optional<std::string> interface;
  std::string drives_log;  ///< on SocketCAN: tau-fake-drive's --target-log
  double jog_speed_m_s = 0.02;
  double jog_timeout_s = 0.01;
  int rest_periods = 2;
  bool strict_supervision = false;
  std::string role;  ///< internal: "client" or "pong" in the child processes
};

Options parse_args(int argc, char** argv) {
  Options o;
  tau::cli::Parser p("tau-latency");
  p.set_help(kHelp);
  p.integer("-n, --count", "N", o.count, 1, 1'000'000);
  p.string("-c, --config", "FILE", o.config_path);
  p.option("--set", "SECTION.KEY=VALUE", [&o](std::string_view v) {
     try {
       tau::service::check_override(v);
     } catch (const tau::service::ConfigError& e) {
       throw tau::cli::UsageError(e.what());
     }
     o.overrides.emplace_back(v);
   }).repeatable();
  p.integer("--domain", "N", o.domain, 0, 232);
  p.string("-i, --interface", "NAME", o.interface);
  p.string("--drives-log", "FILE", o.drives_log);
  p.number("--jog-speed", "M_S", o.jog_speed_m_s, {}, 1e-4, 1.0);
  p.number("--jog-timeout", "S", o.jog_timeout_s, {}, 1e-3, 1.0);
  p.integer("--rest-periods", "N", o.rest_periods, 2, 1000);
  p.flag("--strict-supervision", o.strict_supervision);
  p.string("--role", "ROLE", o.role);
  try {
    const tau::cli::Parsed args = p.parse(argc, argv);
    if (args.help) {
      std::cout << p.help();
      std::exit(0);
    }
    if (!args.positional.empty()) {
      throw tau::cli::UsageError("unexpected argument '" + args.positional.front() + "'");
    }
    if (o.interface && !tau::canopen::is_mem_bus(*o.interface) && o.drives_log.empty()) {
      throw tau::cli::UsageError("--interface " + *o.interface +
                                 " needs --drives-log (tau-fake-drive's --target-log)");
    }
    if (!o.role.empty() && o.role != "client" && o.role != "pong") {
      throw tau::cli::UsageError("--role: 'client' or 'pong', not '" + o.role + "'");
    }
  } catch (const tau::cli::UsageError& e) {
    std::exit(tau::cli::usage_error(p.prog(), e));
  }
  return o;
}

tau::service::ServiceConfig effective_config(const Options& o) {
  std::vector<std::string> overrides;
  if (!o.strict_supervision) {
    overrides.assign(std::begin(kRelaxedSupervision), std::end(kRelaxedSupervision));
  }
  overrides.insert(overrides.end(), o.overrides.begin(), o.overrides.end());
  tau::service::ServiceConfig c =
      o.config_path ? tau::service::load_config(*o.config_path, overrides)
                    : tau::service::parse_config("", "built-in defaults", overrides);
  if (o.interface) {
    c.interface = *o.interface;
  } else if (!tau::canopen::is_mem_bus(c.interface)) {
    c.interface = "mem:latency";
  }
  if (o.domain) c.dds.domain_id = *o.domain;
  c.apply_rates();
  tau::service::validate(c);
  return c;
}

// A child: this program with the parent's arguments and --role; its stdout to `out_path`
// (empty: inherited).
pid_t spawn_role(int argc, char** argv, const std::string& role, const std::string& out_path) {
  std::vector<std::string> args(argv, argv + argc);
  args.emplace_back("--role");
  args.push_back(role);
  std::vector<char*> cargs;
  cargs.reserve(args.size() + 1);
  for (std::string& a : args) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (!out_path.empty()) {
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0600);
  }
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, "/proc/self/exe", &actions, nullptr, cargs.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    throw std::runtime_error("cannot start the " + role + " process: " + std::strerror(rc));
  }
  return pid;
}

int wait_child(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::vector<WrittenCommand> read_commands(const std::string& path) {
  std::vector<WrittenCommand> out;
  std::ifstream in(path);
  std::string word;
  long long write_ns = 0;
  int accepted = 0;
  while (in >> word >> write_ns >> accepted) {
    if (word == "command") out.push_back({write_ns, accepted == 1});
  }
  return out;
}

struct CommandRun {
  std::vector<WrittenCommand> commands;
  std::vector<std::vector<TargetSample>> drives;
  std::string description;
  int client_status = 0;
};

// The drives' RPDO1 record: the in-process fake drives', or tau-fake-drive's target log (which
// it flushes every 200 ms while frames come: read after a few flushes).
std::vector<std::vector<TargetSample>> drive_record(InProcessController& controller,
                                                    const std::string& drives_log) {
  std::vector<std::vector<TargetSample>> out;
  if (tau::fake::DriveRunner* drives = controller.drives(); drives != nullptr) {
    for (const std::uint8_t node : drives->nodes()) {
      std::vector<TargetSample>& samples = out.emplace_back();
      for (const tau::fake::TargetRecord& r : drives->targets(node)) {
        samples.push_back({r.rx_time_ns, r.target_counts});
      }
    }
    return out;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  std::ifstream in(drives_log);
  if (!in) throw std::runtime_error("cannot read the drives' log " + drives_log);
  return parse_target_log(in);
}

CommandRun run_commands(int argc, char** argv, const tau::service::ServiceConfig& config,
                        const std::string& drives_log) {
  char path[] = "/tmp/tau-latency-XXXXXX";
  const int fd = ::mkstemp(path);
  if (fd < 0) throw std::runtime_error(std::string("mkstemp: ") + std::strerror(errno));
  ::close(fd);
  CommandRun run;
  {
    InProcessController controller(config);
    const pid_t client = spawn_role(argc, argv, "client", path);
    run.client_status = wait_child(client);
    run.description = controller.description();
    run.drives = drive_record(controller, drives_log);
  }
  run.commands = read_commands(path);
  ::unlink(path);
  return run;
}

std::string us(std::int64_t ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f us", static_cast<double>(ns) / 1000.0);
  return buf;
}

void print_summary(const char* what, const Summary& s) {
  std::cout << "  " << what << ": p50 " << us(s.p50_ns) << ", p99 " << us(s.p99_ns) << ", max "
            << us(s.max_ns) << " (" << s.count << " values)\n";
}

int report(const tau::service::ServiceConfig& config, bool strict, const CommandRun& run,
           const PingResult& ping) {
  const std::vector<CommandResult> results = match_commands(run.commands, run.drives);
  const Summary cmd = summarize(moved_latencies(results));
  const Summary rtt = summarize(ping.round_trip_ns);
  const std::int64_t period_ns = config.master.cycle_period_ns;
  std::cout << "tau-latency: " << run.description << "\n"
            << "tau-latency: loop " << config.rate_hz << " Hz (period " << us(period_ns)
            << "), DDS domain " << config.dds.domain_id << ", supervision "
            << (strict ? "as configured" : "relaxed (see --help)") << "\n"
            << "command-to-motion (client dds_write of JOG -> first RPDO1 with a changed target "
               "at the fake drives):\n"
            << "  commands " << run.commands.size() << ", moved "
            << count_of(results, Outcome::kMoved) << ", not at rest "
            << count_of(results, Outcome::kNotAtRest) << ", no motion "
            << count_of(results, Outcome::kNoMotion) << ", rejected "
            << count_of(results, Outcome::kRejected) << "\n";
  print_summary("latency", cmd);
  std::cout << "DDS round trip (tau_msg_Command ping/pong between two processes, command QoS):\n"
            << "  round trips " << rtt.count << ", lost " << ping.lost << "\n";
  print_summary("round trip", rtt);
  const std::int64_t goal_ns = period_ns + rtt.p99_ns / 2;
  const bool met = cmd.count > 0 && cmd.p99_ns <= goal_ns;
  std::cout << "goal: command-to-motion p99 " << us(cmd.p99_ns) << " <= loop period "
            << us(period_ns) << " + DDS one-way p99 (round trip p99 / 2) " << us(rtt.p99_ns / 2)
            << " = " << us(goal_ns) << ": " << (met ? "met" : "NOT met") << "\n";
  std::cout << "tau-latency: moved " << count_of(results, Outcome::kMoved) << "/"
            << run.commands.size() << ", p99 " << us(cmd.p99_ns) << ", goal " << us(goal_ns) << ", "
            << (met ? "met" : "not met") << "\n";
  const bool all_moved = run.client_status == 0 && !run.commands.empty() &&
                         count_of(results, Outcome::kMoved) == run.commands.size();
  if (run.client_status != 0) {
    std::cerr << "tau-latency: the client exited " << run.client_status << "\n";
  }
  return all_moved && ping.lost == 0 ? 0 : 1;
}

int run(int argc, char** argv, const Options& o) {
  const tau::service::ServiceConfig config = effective_config(o);
  const std::int64_t period_ns = config.master.cycle_period_ns;
  if (o.role == "client") {
    return run_client(
        {config.dds, o.count, period_ns, o.jog_speed_m_s, o.jog_timeout_s, o.rest_periods});
  }
  if (o.role == "pong") return run_pong(config.dds);
  std::cerr << "tau-latency: " << o.count << " JOG commands on " << config.interface << "\n";
  const CommandRun commands = run_commands(argc, argv, config, o.drives_log);
  std::cerr << "tau-latency: " << o.count << " DDS round trips\n";
  const pid_t pong = spawn_role(argc, argv, "pong", "");
  const PingResult ping = run_ping(config.dds, o.count, period_ns);
  if (const int rc = wait_child(pong); rc != 0) {
    std::cerr << "tau-latency: pong exited " << rc << "\n";
  }
  return report(config, o.strict_supervision, commands, ping);
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parse_args(argc, argv);
  try {
    return run(argc, argv, options);
  } catch (const std::exception& e) {
    std::cerr << "tau-latency: " << e.what() << "\n";
    return 1;
  }
}
