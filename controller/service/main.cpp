// tau-controller: the TAU robot's real-time controller service.
//
// Threads: the real-time loop (SCHED_FIFO when permitted) runs Controller::step() on absolute
// CLOCK_MONOTONIC deadlines over the CANopen master; the main thread runs the DDS bridge
// (commands in, replies and state out) and the systemd notifications. They share only the
// controller's SPSC rings and a few atomics.
#include <systemd/sd-daemon.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "tau/dds/dds.hpp"
#include "tau/canopen/master.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/loop/controller.hpp"
#include "tau/loop/cyclic.hpp"
#include "tau/loop/rt_setup.hpp"
#include "tau/service/canopen_bus.hpp"
#include "tau/service/config.hpp"

namespace {

constexpr const char* kDefaultConfig = "/etc/tau/controller.toml";

constexpr const char* kHelp = R"(usage: tau-controller [options]

The TAU robot controller: a fixed-rate loop (250 Hz .. 1 kHz) computing compensated joint
setpoints for three CiA 402 drives over SocketCAN, commanded over DDS (tau/command,
tau/command_reply, tau/state).

options:
  -c, --config FILE     configuration (default /etc/tau/controller.toml; if that file does
                        not exist and no --config is given, built-in defaults are used)
  -i, --interface NAME  CAN interface, overrides [can] interface
      --rate-hz HZ      loop rate, overrides [loop] rate_hz (250 .. 1000)
      --geometry FILE   robot geometry TOML, overrides [robot] geometry (default tau-ref-1)
      --table FILE      compensation table, overrides [robot] table (default: none)
      --domain N        DDS domain, overrides [dds] domain
      --robot-id N      DDS robot id, overrides [dds] robot_id
      --rt-priority N   SCHED_FIFO priority 1..99, 0 = none; overrides [loop] rt_priority
      --check           load and check the configuration, geometry and table, then exit
  -h, --help            this text

exit status: 0 after a clean stop (SIGTERM/SIGINT: controlled stop, drives disabled),
1 on a configuration or start-up error (one line on stderr), 2 on bad usage.
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

struct Options {
  std::string config_path;
  bool config_given = false;
  std::optional<std::string> interface, geometry, table;
  std::optional<double> rate_hz;
  std::optional<long> domain, robot_id, rt_priority;
  bool check = false;
};

[[noreturn]] void usage_error(const std::string& what) {
  std::cerr << "tau-controller: " << what << " (see --help)\n";
  std::exit(2);
}

long parse_int(const std::string& flag, const std::string& text) {
  try {
    std::size_t used = 0;
    const long v = std::stol(text, &used);
    if (used != text.size()) throw std::invalid_argument(text);
    return v;
  } catch (const std::exception&) {
    usage_error(flag + " takes an integer, not '" + text + "'");
  }
}

double parse_double(const std::string& flag, const std::string& text) {
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used != text.size()) throw std::invalid_argument(text);
    return v;
  } catch (const std::exception&) {
    usage_error(flag + " takes a number, not '" + text + "'");
  }
}

Options parse_args(int argc, char** argv) {
  Options o;
  o.config_path = kDefaultConfig;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error(a + " needs a value");
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::cout << kHelp;
      std::exit(0);
    } else if (a == "-c" || a == "--config") {
      o.config_path = value();
      o.config_given = true;
    } else if (a == "-i" || a == "--interface") {
      o.interface = value();
    } else if (a == "--rate-hz") {
      o.rate_hz = parse_double(a, value());
    } else if (a == "--geometry") {
      o.geometry = value();
    } else if (a == "--table") {
      o.table = value();
    } else if (a == "--domain") {
      o.domain = parse_int(a, value());
    } else if (a == "--robot-id") {
      o.robot_id = parse_int(a, value());
    } else if (a == "--rt-priority") {
      o.rt_priority = parse_int(a, value());
    } else if (a == "--check") {
      o.check = true;
    } else {
      usage_error("unknown option '" + a + "'");
    }
  }
  return o;
}

tau::service::ServiceConfig effective_config(const Options& o) {
  tau::service::ServiceConfig c;
  std::FILE* probe = std::fopen(o.config_path.c_str(), "r");
  if (probe != nullptr) {
    std::fclose(probe);
    c = tau::service::load_config(o.config_path);
  } else if (o.config_given) {
    throw tau::service::ConfigError(o.config_path + ": cannot open the configuration file: " +
                                    std::strerror(errno));
  }
  if (o.interface) c.interface = *o.interface;
  if (o.rate_hz) c.rate_hz = *o.rate_hz;
  if (o.geometry) c.geometry = *o.geometry;
  if (o.table) c.table = *o.table;
  if (o.domain) {
    if (*o.domain < 0 || *o.domain > 232) usage_error("--domain is 0 .. 232");
    c.domain = static_cast<std::uint32_t>(*o.domain);
  }
  if (o.robot_id) {
    if (*o.robot_id < 0 || *o.robot_id > 0xFFFFFFFFL) usage_error("--robot-id is 0 .. 4294967295");
    c.robot_id = static_cast<std::uint32_t>(*o.robot_id);
  }
  if (o.rt_priority) c.rt_priority = static_cast<int>(*o.rt_priority);
  tau::service::validate(c);
  return c;
}

tau::loop::Command to_loop(const tau_msg_Command& m, bool& known) {
  tau::loop::Command c;
  c.seq = m.seq;
  known = true;
  switch (m.kind) {
    case tau_msg_COMMAND_ENABLE: c.kind = tau::loop::CommandKind::kEnable; break;
    case tau_msg_COMMAND_DISABLE: c.kind = tau::loop::CommandKind::kDisable; break;
    case tau_msg_COMMAND_MOVE_TO: c.kind = tau::loop::CommandKind::kMoveTo; break;
    case tau_msg_COMMAND_STOP: c.kind = tau::loop::CommandKind::kStop; break;
    case tau_msg_COMMAND_FAULT_RESET: c.kind = tau::loop::CommandKind::kFaultReset; break;
    default: known = false;
  }
  c.target_m = {m.target_m[0], m.target_m[1], m.target_m[2]};
  c.max_speed_m_s = m.max_speed_m_s;
  c.max_accel_m_s2 = m.max_accel_m_s2;
  return c;
}

tau_msg_RobotState to_dds(const tau::loop::Snapshot& s) {
  tau_msg_RobotState m{};
  m.cycle = s.cycle;
  m.stamp_ns = s.stamp_ns;
  m.mode = static_cast<tau_msg_RobotMode>(static_cast<int>(s.mode));
  for (int i = 0; i < 3; ++i) {
    m.tcp_command_m[i] = s.tcp_command_m[i];
    m.tcp_actual_m[i] = s.tcp_actual_m[i];
    m.joint_command_rad[i] = s.joint_command_rad[i];
    m.joint_actual_rad[i] = s.joint_actual_rad[i];
    m.drive_state[i] = s.statusword[i];
  }
  m.fault_code = s.fault_code;
  tau::dds::copy_bounded(m.fault_text, sizeof m.fault_text, s.fault_text);
  m.last_command_seq = s.last_command_seq;
  return m;
}

void log_drive_states(const tau::canopen::DriveStates& d) {
  std::cerr << "tau-controller: fault at master cycle " << d.cycle << "; bus "
            << tau::can::to_string(d.bus.controller) << (d.bus.fault ? " (fault)" : "") << ", "
            << d.bus.frames_received << " frames received, " << d.bus.rx_kernel_drops
            << " dropped by the kernel, " << d.bus.tx_dropped << " TX dropped, "
            << d.bus.malformed_frames << " malformed\n";
  for (std::size_t i = 0; i < d.count; ++i) {
    const tau::canopen::DriveState& s = d.drives[i];
    char faults[160];
    tau::canopen::describe_faults(s.faults, faults, sizeof faults);
    char line[400];
    std::snprintf(line, sizeof line,
                  "  drive %u: %s, NMT %s, statusword 0x%04x, position %s, TPDO1 missed %u, "
                  "EMCY 0x%04x (%u), faults [%s]",
                  s.node_id, std::string(tau::cia402::to_string(s.power)).c_str(),
                  std::string(tau::canopen::to_string(s.nmt)).c_str(), s.statusword,
                  s.position_valid ? "valid" : "never received", s.tpdo1_missed_cycles,
                  s.last_emcy_code, s.emcy_count, faults);
    std::cerr << line << "\n";
  }
}

int run(const Options& options) {
  const tau::service::ServiceConfig config = effective_config(options);
  const tau::kin::Geometry geometry = tau::kin::load_geometry_or_reference(config.geometry);
  std::optional<tau::comp::Table> table;
  if (!config.table.empty()) table = tau::comp::load_table(config.table, geometry);

  const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / config.rate_hz));
  tau::canopen::MasterConfig mc;
  mc.cycle_period_ns = period_ns;
  mc.bitrate = config.bitrate;
  mc.tpdo_timeout_cycles = config.tpdo_timeout_cycles;
  mc.drive_consumer_timeout_ms = config.drive_consumer_timeout_ms;
  mc.sdo_timeout_ms = config.sdo_timeout_ms;
  mc.boot_timeout_ms = config.boot_timeout_ms;
  mc.drive_sync_supervision = config.drive_sync_supervision;
  std::array<tau::canopen::AxisScale, 3> scales{};
  for (std::size_t i = 0; i < 3; ++i) {
    tau::canopen::DriveConfig d;
    d.node_id = config.nodes[i];
    d.scale.counts_per_rad = config.counts_per_rad;
    d.scale.zero_offset_counts = config.zero_offset_counts[i];
    d.following_error_window_counts = config.following_error_window_counts;
    d.heartbeat_timeout_ms = config.heartbeat_timeout_ms;
    scales[i] = d.scale;
    mc.drives.push_back(d);
  }

  tau::loop::ControllerConfig cc;
  cc.period_s = static_cast<double>(period_ns) * 1e-9;
  cc.default_limits = {config.default_speed_m_s, config.default_accel_m_s2, config.jerk_m_s3};
  cc.max_limits = {config.max_speed_m_s, config.max_accel_m_s2, config.jerk_m_s3};
  cc.following_window_rad = config.following_window_rad;
  cc.feedback_loss_cycles = config.feedback_loss_cycles;
  cc.enable_timeout_s = config.enable_timeout_s;
  cc.snapshot_every = std::max(1, static_cast<int>(std::lround(config.rate_hz / config.state_rate_hz)));
  auto controller = std::make_unique<tau::loop::Controller>(geometry, table ? &*table : nullptr, cc);

  std::cerr << "tau-controller: geometry " << geometry.name << ", "
            << (table ? "compensation table " + config.table : std::string("no compensation table"))
            << ", " << config.rate_hz << " Hz on " << config.interface << ", drives "
            << int(config.nodes[0]) << "," << int(config.nodes[1]) << "," << int(config.nodes[2])
            << "\n";
  if (options.check) {
    std::cerr << "tau-controller: configuration OK\n";
    return 0;
  }

  tau::canopen::EndpointChannel channel(tau::canopen::Master::endpoint_config(mc, config.interface));
  tau::canopen::Master master(mc, channel);
  std::cerr << "tau-controller: bus load " << master.budget().load_worst_percent
            << " % worst case; starting the drives\n";
  master.start();
  std::cerr << "tau-controller: drives configured (CSP, SYNC " << period_ns / 1000 << " us)\n";

  tau::dds::BridgeConfig bc;
  bc.domain_id = config.domain;
  bc.robot_id = config.robot_id;
  bc.topic_prefix = config.topic_prefix;
  tau::dds::RobotEndpoint dds(bc);

  tau::service::CanopenDriveBus bus(master, config.feedback_max_missed_syncs);
  std::atomic<bool> rt_stop{false};
  std::atomic<std::uint64_t> rt_cycles{0};
  std::atomic<std::uint64_t> rt_overruns{0};
  std::atomic<std::int64_t> rt_max_latency{0};
  std::atomic<int> rt_mode{0};
  // On every entry into fault the loop hands a copy of the master's view to this thread,
  // which logs it (statusword, NMT state, TPDO freshness, latched causes per drive).
  auto diagnostics = std::make_unique<tau::loop::SpscRing<tau::canopen::DriveStates, 4>>();

  std::thread rt([&] {
    tau::loop::RtOptions ro;
    ro.fifo_priority = config.rt_priority;
    ro.cpu = config.cpu;
    const tau::loop::RtReport report = tau::loop::setup_realtime(ro);
    for (const auto& f : report.failed) std::cerr << "tau-controller: real-time: " << f << "\n";
    tau::loop::CyclicTimer<> timer(period_ns);
    timer.start();
    tau::loop::Mode previous = controller->mode();
    while (!rt_stop.load(std::memory_order_relaxed)) {
      const std::int64_t deadline = timer.wait_next();
      controller->step(deadline, bus);
      if (controller->mode() == tau::loop::Mode::kFault && previous != tau::loop::Mode::kFault) {
        (void)diagnostics->try_push(bus.states());
      }
      previous = controller->mode();
      rt_cycles.store(timer.stats().cycles, std::memory_order_relaxed);
      rt_overruns.store(timer.stats().overruns, std::memory_order_relaxed);
      rt_max_latency.store(timer.stats().max_latency_ns, std::memory_order_relaxed);
      rt_mode.store(static_cast<int>(controller->mode()), std::memory_order_relaxed);
    }
  });

  sd_notify(0, "READY=1\nSTATUS=drives configured, loop running, waiting for commands");
  std::cerr << "tau-controller: ready; DDS domain " << config.domain << ", robot " << config.robot_id
            << ", topics " << config.topic_prefix << "/{command,command_reply,state}\n";

  std::uint64_t watched_cycles = 0;
  auto last_watch = std::chrono::steady_clock::now();
  std::optional<std::chrono::steady_clock::time_point> stopping_since;
  int exit_code = 0;
  for (;;) {
    if (g_stop.load() && !stopping_since) {
      stopping_since = std::chrono::steady_clock::now();
      sd_notify(0, "STOPPING=1\nSTATUS=controlled stop");
      tau::loop::Command c;
      c.kind = tau::loop::CommandKind::kDisable;
      (void)controller->commands().try_push(c);
    }
    if (stopping_since) {
      const auto mode = static_cast<tau::loop::Mode>(rt_mode.load());
      const bool settled = mode == tau::loop::Mode::kDisabled || mode == tau::loop::Mode::kFault;
      if (settled || std::chrono::steady_clock::now() - *stopping_since > std::chrono::seconds(5)) {
        if (!settled) {
          std::cerr << "tau-controller: the robot did not come to rest within 5 s\n";
          exit_code = 1;
        }
        break;
      }
    }
    if (auto cmd = dds.take_command(10)) {
      bool known = false;
      const tau::loop::Command c = to_loop(*cmd, known);
      if (!known) {
        dds.reply(cmd->seq, false, "unknown command kind");
      } else if (stopping_since) {
        dds.reply(cmd->seq, false, "controller is shutting down");
      } else if (!controller->commands().try_push(c)) {
        dds.reply(cmd->seq, false, "command queue full: retry");
      }
    }
    tau::loop::Reply r;
    while (controller->replies().try_pop(r)) dds.reply(r.seq, r.accepted, r.reason);
    tau::canopen::DriveStates diag;
    while (diagnostics->try_pop(diag)) log_drive_states(diag);
    tau::loop::Snapshot s;
    std::optional<tau::loop::Snapshot> latest;
    while (controller->snapshots().try_pop(s)) latest = s;
    if (latest) {
      tau_msg_RobotState m = to_dds(*latest);
      m.overruns = rt_overruns.load(std::memory_order_relaxed);
      m.max_latency_ns = rt_max_latency.load(std::memory_order_relaxed);
      dds.publish_state(m);
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - last_watch > std::chrono::milliseconds(200)) {
      const std::uint64_t cycles = rt_cycles.load(std::memory_order_relaxed);
      if (cycles != watched_cycles) sd_notify(0, "WATCHDOG=1");  // only while the loop runs
      watched_cycles = cycles;
      last_watch = now;
    }
  }
  rt_stop.store(true);
  rt.join();
  tau::canopen::DriveStates final_states;
  master.snapshot(final_states);  // the loop thread has ended: safe to read here
  const tau::canopen::BusState& b = final_states.bus;
  std::cerr << "tau-controller: stopped after " << rt_cycles.load() << " cycles, "
            << rt_overruns.load() << " overruns, max wake-up latency "
            << rt_max_latency.load() / 1000 << " us\n"
            << "tau-controller: CAN " << b.tx_frames << " frames sent (" << b.tx_dropped
            << " dropped), " << b.frames_received << " received (" << b.rx_kernel_drops
            << " lost in the kernel, " << b.malformed_frames << " malformed, " << b.foreign_frames
            << " foreign, " << b.error_frames << " error frames)\n";
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parse_args(argc, argv);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  try {
    return run(options);
  } catch (const std::exception& e) {
    std::cerr << "tau-controller: " << e.what() << "\n";
    sd_notifyf(0, "STATUS=failed: %s", e.what());
    return 1;
  }
}
