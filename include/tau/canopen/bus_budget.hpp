#pragma once
// CAN bus budget for the cyclic CSP traffic (reference §4.6, can-utils canframelen.c).
//
// Bits per 11-bit classic frame with n data bytes, 3 IFS bits included:
//   no stuffing      47 + 8n
//   worst stuffing   (34 + 8n - 1)/4 + 34 + 8n + 13   (about 55 + 10n; canbusload's default)
// The cyclic set per SYNC is 1 SYNC + one RPDO1 and one TPDO1 per drive; TPDO2 adds one frame per
// drive every n-th SYNC; heartbeats (drives and master) add a little on average.
#include <cstdint>
#include <string>

namespace tau::canopen {

[[nodiscard]] constexpr std::uint32_t frame_bits_no_stuffing(unsigned data_bytes) noexcept {
  return 47 + 8 * data_bytes;
}
[[nodiscard]] constexpr std::uint32_t frame_bits_worst_case(unsigned data_bytes) noexcept {
  return (34 + 8 * data_bytes - 1) / 4 + 34 + 8 * data_bytes + 13;
}

struct BusBudgetInput {
  unsigned drives = 3;
  double cycle_hz = 1000.0;
  std::uint32_t bitrate = 1'000'000;   ///< bit/s
  bool sync_counter = false;           ///< SYNC with the counter byte (DLC 1)
  unsigned rpdo_bytes = 6;             ///< RPDO1: controlword + target position
  unsigned tpdo1_bytes = 6;            ///< TPDO1: statusword + position actual
  unsigned tpdo2_every_n_syncs = 0;    ///< 0 = no TPDO2
  unsigned tpdo2_bytes = 8;            ///< TPDO2: velocity actual + following error actual
  std::uint32_t drive_heartbeat_ms = 0;   ///< 0 = none
  std::uint32_t master_heartbeat_ms = 0;  ///< 0 = none
};

struct BusBudget {
  /// Frames sent in every cycle (SYNC, RPDOs, TPDO1s): they must fit into one period.
  double critical_bits_worst = 0.0;
  double critical_bits_no_stuffing = 0.0;
  /// The heaviest cycle (with the TPDO2s; they have lower priority and may spill over).
  double peak_bits_worst = 0.0;
  /// Mean over cycles, TPDO2 and heartbeats included.
  double mean_bits_worst = 0.0;
  double mean_bits_no_stuffing = 0.0;
  double period_bits = 0.0;  ///< bitrate / cycle rate
  /// Loads in percent of the bus time [%].
  double load_worst_percent = 0.0;       ///< mean, worst-case stuffing
  double load_no_stuffing_percent = 0.0;  ///< mean, no stuffing
  double critical_load_worst_percent = 0.0;
  double peak_load_worst_percent = 0.0;
  [[nodiscard]] bool fits() const noexcept {
    return load_worst_percent <= 100.0 && critical_load_worst_percent <= 100.0;
  }
};

[[nodiscard]] BusBudget compute_bus_budget(const BusBudgetInput& input) noexcept;
/// One line: "3 drives at 1000 Hz on 1000 kbit/s: 745 bits/cycle worst case, load 61.7-74.8 %".
[[nodiscard]] std::string describe(const BusBudgetInput& input, const BusBudget& budget);
/// Throws std::invalid_argument with the figures when the budget does not fit (> 100 %) or
/// the input is unusable (no drives, rate or bitrate <= 0, PDO longer than 8 bytes).
BusBudget check_bus_budget(const BusBudgetInput& input);

}  // namespace tau::canopen
