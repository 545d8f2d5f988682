#include "tau/canopen/bus_budget.hpp"

#include <cstdio>
#include <stdexcept>

namespace tau::canopen {

BusBudget compute_bus_budget(const BusBudgetInput& in) noexcept {
  BusBudget b{};
  const unsigned sync_bytes = in.sync_counter ? 1 : 0;
  const double n = in.drives;
  b.critical_bits_worst = frame_bits_worst_case(sync_bytes) +
                          n * (frame_bits_worst_case(in.rpdo_bytes) +
                               frame_bits_worst_case(in.tpdo1_bytes));
  b.critical_bits_no_stuffing = frame_bits_no_stuffing(sync_bytes) +
                                n * (frame_bits_no_stuffing(in.rpdo_bytes) +
                                     frame_bits_no_stuffing(in.tpdo1_bytes));
  const double tpdo2_worst = in.tpdo2_every_n_syncs > 0 ? n * frame_bits_worst_case(in.tpdo2_bytes) : 0.0;
  const double tpdo2_plain = in.tpdo2_every_n_syncs > 0 ? n * frame_bits_no_stuffing(in.tpdo2_bytes) : 0.0;
  const double every = in.tpdo2_every_n_syncs > 0 ? in.tpdo2_every_n_syncs : 1.0;
  b.peak_bits_worst = b.critical_bits_worst + tpdo2_worst;
  // Heartbeats: 1 byte each, per cycle on average.
  double hb_per_cycle = 0.0;
  if (in.cycle_hz > 0.0) {
    if (in.drive_heartbeat_ms > 0) hb_per_cycle += n * 1000.0 / in.drive_heartbeat_ms / in.cycle_hz;
    if (in.master_heartbeat_ms > 0) hb_per_cycle += 1000.0 / in.master_heartbeat_ms / in.cycle_hz;
  }
  b.mean_bits_worst = b.critical_bits_worst + tpdo2_worst / every + hb_per_cycle * frame_bits_worst_case(1);
  b.mean_bits_no_stuffing =
      b.critical_bits_no_stuffing + tpdo2_plain / every + hb_per_cycle * frame_bits_no_stuffing(1);
  b.period_bits = in.cycle_hz > 0.0 ? in.bitrate / in.cycle_hz : 0.0;
  if (b.period_bits > 0.0) {
    b.load_worst_percent = 100.0 * b.mean_bits_worst / b.period_bits;
    b.load_no_stuffing_percent = 100.0 * b.mean_bits_no_stuffing / b.period_bits;
    b.critical_load_worst_percent = 100.0 * b.critical_bits_worst / b.period_bits;
    b.peak_load_worst_percent = 100.0 * b.peak_bits_worst / b.period_bits;
  }
  return b;
}

std::string describe(const BusBudgetInput& in, const BusBudget& b) {
  char text[320];
  std::snprintf(text, sizeof text,
                "%u drive(s) at %g Hz on %g kbit/s%s%s: every cycle %.0f bits worst case "
                "(%.1f %%), mean %.0f-%.0f bits/cycle, bus load %.1f-%.1f %% "
                "(no stuffing - worst case), heaviest cycle %.1f %%",
                in.drives, in.cycle_hz, in.bitrate / 1000.0, in.sync_counter ? ", SYNC counter" : "",
                in.tpdo2_every_n_syncs > 0
                    ? (", TPDO2 every " + std::to_string(in.tpdo2_every_n_syncs) + " SYNC").c_str()
                    : "",
                b.critical_bits_worst, b.critical_load_worst_percent, b.mean_bits_no_stuffing,
                b.mean_bits_worst, b.load_no_stuffing_percent, b.load_worst_percent,
                b.peak_load_worst_percent);
  return text;
}

BusBudget check_bus_budget(const BusBudgetInput& in) {
  if (in.drives == 0) throw std::invalid_argument("bus budget: no drives configured");
  if (!(in.cycle_hz > 0.0)) throw std::invalid_argument("bus budget: cycle rate must be > 0 Hz");
  if (in.bitrate == 0) throw std::invalid_argument("bus budget: bitrate must be > 0 bit/s");
  if (in.rpdo_bytes > 8 || in.tpdo1_bytes > 8 || in.tpdo2_bytes > 8) {
    throw std::invalid_argument("bus budget: a classic CAN PDO carries at most 8 bytes");
  }
  const BusBudget b = compute_bus_budget(in);
  if (!b.fits()) {
    throw std::invalid_argument(
        "bus budget exceeded: " + describe(in, b) +
        "; lower the cycle rate, raise the bitrate, or send TPDO2 less often (or not at all)");
  }
  return b;
}

}  // namespace tau::canopen
