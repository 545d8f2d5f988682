#pragma once
// Configuration of the tau-controller service: one TOML file (default /etc/tau/controller.toml;
// the installed example documents every key), overridable from the command line. Loading
// validates everything and throws ConfigError "file:line: reason" — the real-time loop only
// ever sees a checked configuration.
#include <array>
#include <numbers>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace tau::service {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ServiceConfig {
  // [can]
  std::string interface = "can0";
  std::uint32_t bitrate = 1'000'000;          ///< [bit/s], for the bus budget
  std::vector<std::uint8_t> nodes{1, 2, 3};   ///< drive node-IDs of arms 1, 2, 3
  double counts_per_rad = 1048576.0 * 64.0 / (2.0 * std::numbers::pi);  ///< [counts/rad]
  std::array<std::int32_t, 3> zero_offset_counts{0, 0, 0};  ///< drive counts at theta = 0
  std::uint32_t following_error_window_counts = 200'000;   ///< 0x6065 [counts]
  std::uint32_t tpdo_timeout_cycles = 3;       ///< TPDO1 missing this many SYNCs -> fault
  std::uint32_t feedback_max_missed_syncs = 1;  ///< older feedback is not used by the loop
  std::uint16_t heartbeat_timeout_ms = 150;    ///< master's consumer time per drive [ms]
  std::uint16_t drive_consumer_timeout_ms = 200;  ///< 0x1016 on each drive, watching us [ms]
  std::uint32_t sdo_timeout_ms = 200;          ///< per SDO request during start-up [ms]
  std::uint32_t boot_timeout_ms = 3000;        ///< wait for each drive's boot-up [ms]
  bool drive_sync_supervision = true;          ///< 0x1006 = period (drives time out SYNC)
  // [loop]
  double rate_hz = 1000.0;         ///< 250 .. 1000 [Hz]
  int rt_priority = 80;            ///< SCHED_FIFO 1..99, 0 = do not ask
  int cpu = -1;                    ///< pin the loop to this CPU, -1 = leave
  double following_window_rad = 0.02;  ///< loop-side following-error limit [rad]
  int feedback_loss_cycles = 5;    ///< cycles in a row without fresh drive feedback -> fault
  double enable_timeout_s = 3.0;   ///< ENABLE -> all drives in Operation enabled within this
  // [robot]
  std::string geometry;            ///< geometry TOML; empty = the reference tau-ref-1
  std::string table;               ///< compensation table; empty = no compensation
  // [motion]
  double default_speed_m_s = 0.25;
  double default_accel_m_s2 = 1.0;
  double max_speed_m_s = 1.0;
  double max_accel_m_s2 = 5.0;
  double jerk_m_s3 = 20.0;         ///< path jerk limit of every move and stop
  // [dds]
  std::uint32_t domain = 0;
  std::uint32_t robot_id = 1;
  std::string topic_prefix = "tau";
  double state_rate_hz = 50.0;     ///< state samples per second (≤ rate_hz)
};

/// Parses TOML text (source_name is used in messages); unknown sections or keys are errors.
[[nodiscard]] ServiceConfig parse_config(std::string_view text, const std::string& source_name);
/// Loads a configuration file. Throws ConfigError.
[[nodiscard]] ServiceConfig load_config(const std::string& path);
/// Checks ranges and consistency; throws ConfigError naming the key.
void validate(const ServiceConfig& config);

}  // namespace tau::service
