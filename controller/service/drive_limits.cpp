#include "tau/service/drive_limits.hpp"

#include <climits>
#include <cstdio>
#include <numbers>
#include <string>
#include <utility>

#include "tau/canopen/units.hpp"
#include "tau/service/config.hpp"

namespace tau::service {
namespace {

// theta [rad] -> counts (to_counts()), refusing what int32 counts cannot hold: to_counts()
// saturates there.
std::int32_t counts_of(double theta_rad, const canopen::AxisScale& scale, std::size_t drive) {
  const std::int32_t c = canopen::to_counts(theta_rad, scale);
  if (c == INT32_MIN || c == INT32_MAX) {
    char b[256];
    std::snprintf(b, sizeof b,
                  "[drives] drive %zu: its position limit at %.4f deg is outside int32 counts "
                  "(counts_per_rad %.6g, zero_offset_counts %d); lower "
                  "position_limit_margin_deg or check the scale",
                  drive + 1, theta_rad * 180.0 / std::numbers::pi, scale.counts_per_rad,
                  static_cast<int>(scale.zero_offset_counts));
    throw ConfigError(b);
  }
  return c;
}

}  // namespace

void set_position_limits(canopen::MasterConfig& master, const kin::JointLimits& limits,
                         double margin_rad) {
  for (std::size_t i = 0; i < master.drives.size(); ++i) {
    canopen::DriveConfig& d = master.drives[i];
    if (margin_rad < 0.0) {
      d.position_limit_min_counts = 0;
      d.position_limit_max_counts = 0;
      continue;
    }
    std::int32_t lo = counts_of(limits.theta_min_rad - margin_rad, d.scale, i);
    std::int32_t hi = counts_of(limits.theta_max_rad + margin_rad, d.scale, i);
    if (lo > hi) std::swap(lo, hi);  // a drive counting against the arm's angle
    d.position_limit_min_counts = lo;
    d.position_limit_max_counts = hi;
  }
}

}  // namespace tau::service
