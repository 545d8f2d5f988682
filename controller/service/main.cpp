// tau-controller: the TAU robot's real-time controller service.
//
// Threads: the real-time loop (SCHED_FIFO when permitted) runs Controller::step() on absolute
// CLOCK_MONOTONIC deadlines over the CANopen master; the main thread runs the DDS bridge
// (commands in, replies and state out) and the systemd notifications. They share only the
// controller's SPSC rings and a few atomics.
#include <systemd/sd-daemon.h>

#include <array>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "tau/can/link_info.hpp"
#include "tau/canopen/master.hpp"
#include "tau/canopen/mem_bus.hpp"
#include "tau/cli/args.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/loop/controller.hpp"
#include "tau/service/canopen_bus.hpp"
#include "tau/service/config.hpp"
#include "tau/service/drive_limits.hpp"
#include "tau/service/flight_dump.hpp"
#include "tau/service/flight_recorder.hpp"
#include "tau/service/loop_thread.hpp"
#include "tau/service/middleware.hpp"
#include "tau/service/summary.hpp"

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
      --rt-priority N   SCHED_FIFO priority 1..99, 0 = none; overrides [rt] priority
      --set SECTION.KEY=VALUE
                        overrides any key of the file (repeatable, in order; the options
                        above win over it): VALUE is a TOML value (500, 0.1, true, "vcan1",
                        [1, 2, 3]), or else, unless it begins with a quote, [ or {, the string
                        as written (--set can.interface=vcan1). The [drives.N] tables are
                        set in the file only
      --check           load and check the configuration, geometry and table, then exit
      --print-config    print the effective configuration (file, then options) as TOML and
                        exit; the output is a valid configuration file
      --summary FILE    at exit, write the run's figures (cycles, overruns, wake-up latency
                        and compute time percentiles and histograms, CAN totals) to FILE as
                        JSON, atomically
  -h, --help            this text

exit status: 0 after a clean stop (SIGTERM/SIGINT: controlled stop, drives disabled),
1 on a configuration or start-up error (one line on stderr), 2 on bad usage.
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) {
  g_stop.store(true);
}

struct Options {
  std::string config_path = kDefaultConfig;
  std::optional<std::string> interface, geometry, table;
  std::optional<double> rate_hz;
  std::optional<std::uint32_t> domain, robot_id;
  std::optional<int> rt_priority;
  std::optional<std::string> summary;
  std::vector<std::string> overrides;  ///< --set, each checked on its own
  bool check = false;
  bool print_config = false;
  bool config_given = false;
};

// Parses the command line; exits with 0 after --help and with 2 on bad usage.
Options parse_args(int argc, char** argv) {
  Options o;
  tau::cli::Parser p("tau-controller");
  p.set_help(kHelp);
  p.string("-c, --config", "FILE", o.config_path);
  p.string("-i, --interface", "NAME", o.interface);
  p.number("--rate-hz", "HZ", o.rate_hz);
  p.string("--geometry", "FILE", o.geometry);
  p.string("--table", "FILE", o.table);
  p.integer("--domain", "N", o.domain, 0, 232);
  p.integer("--robot-id", "N", o.robot_id, 0, 0xFFFFFFFFLL);
  p.integer("--rt-priority", "N", o.rt_priority, 0, 99);
  p.option("--set", "SECTION.KEY=VALUE", [&o](std::string_view v) {
     try {
       tau::service::check_override(v);
     } catch (const tau::service::ConfigError& e) {
       throw tau::cli::UsageError(e.what());
     }
     o.overrides.emplace_back(v);
   }).repeatable();
  p.flag("--check", o.check);
  p.flag("--print-config", o.print_config);
  p.string("--summary", "FILE", o.summary);
  try {
    const tau::cli::Parsed args = p.parse(argc, argv);
    if (args.help) {
      std::cout << p.help();
      std::exit(0);
    }
    if (!args.positional.empty()) {
      throw tau::cli::UsageError("unexpected argument '" + args.positional.front() + "'");
    }
  } catch (const tau::cli::UsageError& e) {
    std::exit(tau::cli::usage_error(p.prog(), e));
  }
  o.config_given = p.given("--config");
  return o;
}

tau::service::ServiceConfig effective_config(const Options& o) {
  tau::service::ServiceConfig c;
  std::FILE* probe = std::fopen(o.config_path.c_str(), "r");
  if (probe != nullptr) {
    std::fclose(probe);
    c = tau::service::load_config(o.config_path, o.overrides);
  } else if (o.config_given) {
    throw tau::service::ConfigError(
        o.config_path + ": cannot open the configuration file: " + std::strerror(errno));
  } else if (!o.overrides.empty()) {
    c = tau::service::parse_config("", "built-in defaults", o.overrides);
  }
  if (o.interface) c.interface = *o.interface;
  if (o.rate_hz) c.rate_hz = *o.rate_hz;
  if (o.geometry) c.robot.geometry = *o.geometry;
  if (o.table) c.robot.table = *o.table;
  if (o.domain) c.dds.domain_id = *o.domain;
  if (o.robot_id) c.dds.robot_id = *o.robot_id;
  if (o.rt_priority) c.rt.fifo_priority = *o.rt_priority;
  c.apply_rates();
  tau::service::validate(c);
  return c;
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

void log_bus_totals(const tau::canopen::BusState& b) {
  std::cerr << "tau-controller: CAN " << b.tx_frames << " frames sent (" << b.tx_dropped
            << " dropped), " << b.frames_received << " received (" << b.rx_kernel_drops
            << " lost in the kernel, " << b.malformed_frames << " malformed, " << b.foreign_frames
            << " foreign, " << b.error_frames << " error frames)\n";
}

// Whatever ends the service after the drives were started (a clean stop, a stop that timed
// out, an exception), the drives end disabled: with the loop thread gone, this thread cycles
// the master asking every drive to disable, holding their actual positions, until none is
// enabled (or 2 s pass); then it releases them (Master::release()).
class DriveShutdown {
 public:
  DriveShutdown(tau::canopen::Master& master, std::int64_t period_ns)
      : master_(master), period_ns_(period_ns) {}
  ~DriveShutdown() {
    using tau::cia402::PowerState;
    tau::canopen::DriveStates states;
    master_.snapshot(states);
    std::array<double, tau::canopen::kMaxDrives> hold{};
    for (std::size_t i = 0; i < states.count; ++i) hold[i] = states.drives[i].position_rad;
    master_.disable_all();
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    for (;;) {
      master_.cycle(hold, states);
      bool any_enabled = false;
      for (std::size_t i = 0; i < states.count; ++i) {
        const PowerState p = states.drives[i].power;
        any_enabled =
            any_enabled || p == PowerState::kOperationEnabled || p == PowerState::kQuickStopActive;
      }
      if (!any_enabled) break;
      if (std::chrono::steady_clock::now() > deadline) {
        std::cerr << "tau-controller: a drive is still enabled 2 s after the disable request\n";
        break;
      }
      std::this_thread::sleep_for(std::chrono::nanoseconds(period_ns_));
    }
    // Pre-operational, and no drive watching our heartbeat or SYNC any more: none faults
    // (EMCY 0x8130) when this process is gone.
    try {
      master_.release();
    } catch (const std::exception& e) {
      std::cerr << "tau-controller: " << e.what() << "\n";
    }
  }
  DriveShutdown(const DriveShutdown&) = delete;
  DriveShutdown& operator=(const DriveShutdown&) = delete;

 private:
  tau::canopen::Master& master_;
  std::int64_t period_ns_;
};

// The main thread after start-up: the cell interface, the diagnostics, the systemd watchdog,
// the controlled stop on SIGTERM/SIGINT. Returns the exit status.
int serve(tau::service::Middleware& middleware, tau::service::LoopThread& loop,
          tau::loop::Controller& controller) {
  using Clock = std::chrono::steady_clock;
  using tau::loop::Mode;
  std::uint64_t watched_cycles = 0;
  auto last_watch = Clock::now();
  std::optional<Clock::time_point> stopping_since;
  // STATUS= follows the loop's mode (systemctl status shows it), once per change.
  std::optional<Mode> status_mode;
  auto diagnostics = std::make_unique<tau::service::LoopDiagnostics>();
  for (;;) {
    if (g_stop.load() && !stopping_since) {
      stopping_since = Clock::now();
      sd_notify(0, "STOPPING=1\nSTATUS=controlled stop");
      tau::loop::Command c;  // client 0: the controller's own, no reply goes out
      c.kind = tau::loop::CommandKind::kShutdown;  // [stops] shutdown: a category 1 stop
      (void)controller.commands().try_push(c);
    }
    if (stopping_since) {
      const Mode mode = loop.mode();
      const bool settled = mode == Mode::kDisabled || mode == Mode::kFault;
      // Done once the cell has been sent a state that shows the robot at rest.
      const Mode shown = middleware.last_published().mode;
      if (settled && middleware.published_any() && shown == mode) return 0;
      if (Clock::now() - *stopping_since > std::chrono::seconds(5)) {
        std::cerr << "tau-controller: the robot did not come to rest within 5 s; disabling the "
                     "drives\n";
        return 1;
      }
    }
    if (const Mode m = loop.mode(); !stopping_since && m != status_mode) {
      sd_notifyf(0, "STATUS=mode %s; drives configured, loop running", tau::loop::to_string(m));
      status_mode = m;
    }
    middleware.poll(10, !stopping_since, loop.timing());
    if (loop.pop_diagnostics(*diagnostics)) middleware.publish_diagnostics(*diagnostics);
    std::vector<std::string> failures;
    if (loop.take_setup_failures(failures)) {
      for (const auto& f : failures) std::cerr << "tau-controller: real-time: " << f << "\n";
    }
    tau::canopen::DriveStates report;
    while (loop.pop_fault_report(report)) log_drive_states(report);
    const auto now = Clock::now();
    if (now - last_watch > std::chrono::milliseconds(200)) {
      const std::uint64_t cycles = loop.cycles();
      if (cycles != watched_cycles) sd_notify(0, "WATCHDOG=1");  // only while the loop runs
      watched_cycles = cycles;
      last_watch = now;
    }
  }
}

// What the controller runs with: the geometry, the table, the rate, the bus and each drive's
// EDS/DCF and parameter writes.
void log_configuration(const tau::service::ServiceConfig& config,
                       const tau::kin::Geometry& geometry, bool has_table) {
  const auto& nodes = config.master.drives;
  std::cerr << "tau-controller: geometry " << geometry.name << ", "
            << (has_table ? "compensation table " + config.robot.table
                          : std::string("no compensation table"))
            << ", " << config.rate_hz << " Hz on " << config.interface << ", drives "
            << int(nodes[0].node_id) << "," << int(nodes[1].node_id) << "," << int(nodes[2].node_id)
            << "\n";
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (config.drive_files.at(i).empty() && nodes[i].parameters.empty()) continue;
    std::cerr << "tau-controller: drive node " << int(nodes[i].node_id) << ": "
              << (config.drive_files.at(i).empty()
                      ? std::string("no EDS/DCF")
                      : "the master's writes checked against " + config.drive_files.at(i))
              << ", " << nodes[i].parameters.size() << " parameter writes at start-up\n";
  }
  if (config.position_limit_margin_deg < 0.0) {
    std::cerr << "tau-controller: drives' position limits (0x607D): not written, their own "
                 "stay ([drives] position_limit_margin_deg < 0)\n";
  } else {
    std::cerr << "tau-controller: drives' position limits (0x607D): the joint limits ["
              << geometry.limits.theta_min_rad * 180.0 / std::numbers::pi << ", "
              << geometry.limits.theta_max_rad * 180.0 / std::numbers::pi << "] deg widened by "
              << config.position_limit_margin_deg << " deg, written and read back at start-up\n";
  }
}

// The bus runs at the interface's bitrate, not the configuration's: a real CAN link set to
// another one is refused (vcan has none; then the configured one is only an estimate's).
void check_bitrate(const tau::service::ServiceConfig& config) {
  if (tau::canopen::is_mem_bus(config.interface)) {  // no kernel link to ask
    std::cerr << "tau-controller: " << config.interface << " is an in-memory bus: no link, "
              << config.master.bitrate << " bit/s is the bus-load estimate's\n";
    return;
  }
  const tau::can::BitrateCheck bitrate = tau::can::check_bitrate(
      config.interface, tau::can::read_link_info(config.interface), config.master.bitrate);
  std::cerr << "tau-controller: " << bitrate.message << "\n";
  if (!bitrate.ok) throw std::runtime_error(bitrate.message);
}

// Each started drive's identity, and its error register and history when it had errors.
void log_device_info(const tau::canopen::Master& master,
                     const tau::service::ServiceConfig& config) {
  for (std::size_t i = 0; i < master.drive_count(); ++i) {
    const auto& info = master.device_info(i);
    const auto shown = [](const std::string& s) { return s.empty() ? std::string("-") : s; };
    std::cerr << "tau-controller: drive node " << int(config.master.drives[i].node_id) << ": "
              << shown(info.name) << ", hardware " << shown(info.hardware) << ", software "
              << shown(info.software) << "\n";
    if (info.error_register != 0 || !info.stored_errors.empty()) {
      std::cerr << "tau-controller: drive node " << int(config.master.drives[i].node_id)
                << ": error register 0x" << std::hex << int(info.error_register)
                << " at start-up, error history (newest first):";
      for (const std::uint32_t e : info.stored_errors) std::cerr << " 0x" << (e & 0xFFFFU);
      if (info.stored_errors.empty()) std::cerr << " none";
      std::cerr << std::dec << (info.errors_cleared ? "; cleared (0x1003:0 = 0)" : "")
                << (info.in_fault
                        ? "; the drive is in Fault (its present fault, not a stored error): "
                          "the loop starts in fault, FAULT_RESET clears it"
                        : "")
                << "\n";
    }
  }
}

// [recorder] directory, or systemd's StateDirectory= (the first of $STATE_DIRECTORY), or /tmp.
std::string flight_directory(const tau::service::RecorderConfig& recorder) {
  if (!recorder.directory.empty()) return recorder.directory;
  if (const char* state = std::getenv("STATE_DIRECTORY"); state != nullptr && *state != '\0') {
    const std::string dirs = state;
    return dirs.substr(0, dirs.find(':'));
  }
  return "/tmp";
}

void log_ready(const tau::service::ServiceConfig& config) {
  std::cerr << "tau-controller: ready; DDS domain " << config.dds.domain_id << ", robot "
            << config.dds.robot_id << ", topics " << config.dds.topic_prefix
            << "/{command,command_reply,setpoint,heartbeat,state,event,status,diagnostics}, link "
            << (config.dds.link_timeout_ms > 0
                    ? "timeout " + std::to_string(config.dds.link_timeout_ms) + " ms"
                    : std::string("not supervised"))
            << (config.dds.security.enabled ? ", DDS Security as '" + config.dds.security.identity +
                                                  "' (" + config.dds.security.dir + ")"
                                            : std::string(", no DDS Security"))
            << "\n";
}

// After serve(): the loop thread stopped, the run's figures logged and, with --summary,
// written as JSON.
void finish_run(tau::service::LoopThread& loop, tau::canopen::Master& master,
                const tau::service::ServiceConfig& config, const Options& options, int exit_code) {
  loop.stop();
  tau::canopen::DriveStates final_states;
  master.snapshot(final_states);  // the loop thread has ended: safe to read here
  const tau::service::LoopTiming timing = loop.timing();
  std::cerr << "tau-controller: stopped after " << loop.cycles() << " cycles, " << timing.overruns
            << " overruns, max wake-up latency " << timing.max_latency_ns / 1000 << " us\n";
  tau::service::log_histogram(std::cerr, "wake-up latency", loop.run_latency());
  tau::service::log_histogram(std::cerr, "compute time", loop.run_compute());
  log_bus_totals(final_states.bus);
  if (options.summary) {
    tau::service::RunFigures figures;
    figures.exit_status = exit_code;
    figures.rate_hz = config.rate_hz;
    figures.cycles = loop.cycles();
    figures.overruns = timing.overruns;
    figures.loop_time_ns = loop.run_time_ns();
    figures.latency = &loop.run_latency();
    figures.compute = &loop.run_compute();
    figures.bus = final_states.bus;
    tau::service::write_file_atomically(*options.summary, tau::service::summary_json(figures));
  }
}

int run(const Options& options) {
  tau::service::ServiceConfig config = effective_config(options);
  if (options.print_config) {
    std::cout << tau::service::print_config(config);
    return 0;
  }
  const tau::kin::Geometry geometry = tau::kin::load_geometry_or_reference(config.robot.geometry);
  tau::service::set_position_limits(config.master, geometry.limits,
                                    config.position_limit_margin_deg * std::numbers::pi / 180.0);
  tau::canopen::validate(config.master);
  std::optional<tau::comp::Table> table;
  if (!config.robot.table.empty()) table = tau::comp::load_table(config.robot.table, geometry);
  auto controller = std::make_unique<tau::loop::Controller>(geometry, table ? &*table : nullptr,
                                                            config.controller);
  log_configuration(config, geometry, table.has_value());
  // Before the drives are touched: a secured controller whose files are missing or would be
  // refused (chain, dates, signatures, subject) does not start, and --check says so.
  tau::dds::check_security_files(config.dds.security);
  const std::string recorder_directory = flight_directory(config.recorder);
  if (config.recorder.seconds > 0.0) {
    tau::service::check_flight_directory(recorder_directory);
    const std::size_t cycles = config.recorder.capacity(config.rate_hz);
    std::cerr << "tau-controller: flight recorder: " << config.recorder.seconds << " s (" << cycles
              << " cycles, " << cycles * sizeof(tau::service::FlightRecord) / 1024
              << " KiB), written " << config.recorder.after_fault_s
              << " s after a fault and on DUMP to " << recorder_directory << "\n";
  } else {
    std::cerr << "tau-controller: no flight recorder ([recorder] seconds = 0)\n";
  }
  if (options.check) {
    std::cerr << "tau-controller: configuration OK\n";
    return 0;
  }
  if (options.summary) tau::service::check_writable(*options.summary);

  // The DDS participant (with DDS Security: the plugins check the files again) before the
  // CANopen master: files the plugins refuse stop the start before any CAN frame is sent.
  tau::dds::RobotEndpoint endpoint(config.dds);
  std::cerr << "tau-controller: DDS participant up (domain " << config.dds.domain_id
            << (config.dds.security.enabled
                    ? ", DDS Security as '" + config.dds.security.identity + "')"
                    : std::string(", no DDS Security)"))
            << "\n";

  check_bitrate(config);
  tau::service::BusChannel channel(config);  // mem:NAME also starts the fake drives
  std::cerr << "tau-controller: CAN on " << channel.description() << "\n";
  tau::canopen::Master master(config.master, channel.channel());
  std::cerr << "tau-controller: bus load " << master.budget().load_worst_percent
            << " % worst case; starting the drives\n";
  master.start();
  std::cerr << "tau-controller: drives configured (CSP, SYNC "
            << config.master.cycle_period_ns / 1000 << " us)\n";
  log_device_info(master, config);

  DriveShutdown shutdown(master, config.master.cycle_period_ns);
  tau::service::Middleware middleware(endpoint, *controller, config.dds, config.master.bitrate);
  std::unique_ptr<tau::service::FlightRecorder> recorder;
  std::unique_ptr<tau::service::FlightDumper> dumper;
  if (config.recorder.seconds > 0.0) {
    recorder = std::make_unique<tau::service::FlightRecorder>(
        config.recorder.capacity(config.rate_hz),
        config.recorder.after_fault_cycles(config.rate_hz));
    dumper = std::make_unique<tau::service::FlightDumper>(
        *recorder, tau::service::FlightDumper::Config{
                       recorder_directory, static_cast<std::size_t>(config.recorder.keep_files)});
    middleware.attach_recorder(*recorder, *dumper);
  }
  tau::service::CanopenDriveBus bus(master, config.bus);
  tau::service::LoopThread loop(*controller, bus, bus, config.master.cycle_period_ns, config.rt,
                                recorder.get());
  sd_notify(0, "READY=1\nSTATUS=drives configured, loop running, waiting for commands");
  log_ready(config);

  const int exit_code = serve(middleware, loop, *controller);
  finish_run(loop, master, config, options, exit_code);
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
