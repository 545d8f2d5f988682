#pragma once
// Configuration of the tau-controller service: the composition of its components' own
// configuration structs, one TOML section each (default /etc/tau/controller.toml; every key is
// optional). Each component owns its defaults and its validation; this file adds only what is
// the service's own: which section a key lives in, the product's envelope (rates, speeds) and
// the checks that span two components.
//
//   [can]    interface, and the CANopen master's bus-level settings  -> master (canopen)
//   [drives] the three drives of arms 1, 2, 3                         -> master.drives, bus
//   [drives.N] arm N's drive: EDS/DCF, PDO mappings, [drives.N.sdo]   -> master.drives[N-1]
//   [loop]   rate and supervision of the control loop                 -> rate_hz, controller
//   [motion] path limits of moves and stops                           -> controller (loop)
//   [robot]  geometry and compensation table files                    -> robot
//   [dds]    the cell interface (and its DDS Security)                -> dds, state_rate_hz
//   [rt]     SCHED_FIFO priority and CPU of the loop thread           -> rt (loop)
//   [recorder] the flight recorder: history, post-fault window, files -> recorder
//
// Loading validates everything and throws ConfigError "file[:line]: reason" (or "--set
// ARGUMENT: reason" for a key given on the command line): the real-time loop only ever sees a
// checked configuration. print_config() writes the effective configuration
// as TOML that parse_config() reads back to the same configuration.
#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "tau/canopen/master.hpp"
#include "tau/dds/dds.hpp"
#include "tau/loop/controller.hpp"
#include "tau/loop/rt_setup.hpp"
#include "tau/service/canopen_bus.hpp"

namespace tau::service {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// [robot]: where the robot's calibration lives.
struct RobotFiles {
  std::string geometry;  ///< geometry TOML; empty = the reference tau-ref-1
  std::string table;     ///< compensation table from `tau-calib table`; empty = none
};

/// [recorder]: the flight recorder (flight_recorder.hpp, README "Flight recorder").
struct RecorderConfig {
  double seconds = 10.0;       ///< history kept [s]; 0 = no recorder
  double after_fault_s = 0.5;  ///< a fault's recording is made this long after it [s]
  /// Where recordings are written; empty = $STATE_DIRECTORY (systemd's StateDirectory=) when
  /// set, else /tmp. Checked at start-up.
  std::string directory;
  std::int64_t keep_files = 20;  ///< older recordings beyond this many are removed

  /// Cycles of history and of the post-fault window at `rate_hz`.
  [[nodiscard]] std::size_t capacity(double rate_hz) const noexcept;
  [[nodiscard]] std::size_t after_fault_cycles(double rate_hz) const noexcept;
};

struct ServiceConfig {
  /// The service's defaults: the components' own, with three drives (node-IDs 1, 2, 3),
  /// SCHED_FIFO priority 80 for the loop and the derived periods set for 1 kHz.
  ServiceConfig();

  std::string interface = "can0";  ///< [can] SocketCAN interface
  /// [can] bus-level settings, [drives] per drive. cycle_period_ns follows rate_hz.
  canopen::MasterConfig master;
  CanopenDriveBus::Config bus;  ///< [drives] how the loop reads the drives' feedback
  double rate_hz = 1000.0;      ///< [loop] 250 .. 1000 [Hz]
  /// [loop] supervision, [motion] limits. period_s and snapshot_every follow the rates.
  loop::ControllerConfig controller;
  RobotFiles robot;  ///< [robot]
  /// [drives.N] dcf: each arm's drive's EDS/DCF (absolute path; empty = none). The master's
  /// writes were checked against it and its ParameterValues are in master.drives[i].parameters.
  std::array<std::string, 3> drive_files;
  dds::BridgeConfig dds;        ///< [dds]
  double state_rate_hz = 50.0;  ///< [dds] state samples per second (≤ rate_hz)
  /// [drives] the drives' own software position limits (0x607D) lie this far outside the
  /// geometry's joint limits [deg]; negative: none written (set_position_limits()).
  double position_limit_margin_deg = 2.0;
  loop::RtOptions rt;           ///< [rt]
  RecorderConfig recorder;      ///< [recorder]

  /// Sets what follows the rates (master SYNC period, loop period, snapshot decimation) from
  /// rate_hz and state_rate_hz; call after changing either.
  void apply_rates();
};

/// Checks one override "SECTION.KEY=VALUE" (tau-controller --set) on its own: KEY is a key of
/// [SECTION] (the [drives.N] tables are not), VALUE a TOML value of the key's type and range.
/// VALUE text that is not a TOML value and does not begin with a quote, '[' or '{' is the
/// string as written (`can.interface=vcan1`, `robot.table=/etc/tau/table.bin`); an empty one
/// is the empty string. Throws ConfigError "--set ARGUMENT: reason".
void check_override(std::string_view argument);
/// Parses TOML text (source_name is used in messages); unknown sections or keys are errors.
/// `overrides` (check_override()) replace the text's values before anything is checked;
/// messages about them name the argument ("--set loop.rate_hz=2000: [loop] rate_hz ...").
[[nodiscard]] ServiceConfig parse_config(std::string_view text, const std::string& source_name,
                                         const std::vector<std::string>& overrides = {});
/// Loads a configuration file, with `overrides` as parse_config(). Throws ConfigError.
[[nodiscard]] ServiceConfig load_config(const std::string& path,
                                        const std::vector<std::string>& overrides = {});
/// Checks ranges and consistency (the service's and every component's); throws ConfigError
/// naming the section and the key.
void validate(const ServiceConfig& config);
/// The configuration as TOML, every key, in section order; parse_config() of it gives `config`.
[[nodiscard]] std::string print_config(const ServiceConfig& config);

}  // namespace tau::service
