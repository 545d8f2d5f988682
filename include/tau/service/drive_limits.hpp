#pragma once
// The drives' own software position limits (CiA 402 0x607D) from the arm's joint limits: a
// second line of defence below the controller's checks, in the drives themselves. Each drive
// stops its axis `margin_rad` outside the geometry's [theta_min, theta_max] ([drives]
// position_limit_margin_deg), in its own counts (AxisScale: counts per radian, zero offset);
// the master writes them at start-up and reads them back (tau/canopen/configurator.hpp).
#include "tau/canopen/config.hpp"
#include "tau/kin/geometry.hpp"

namespace tau::service {

/// Sets every drive's position_limit_{min,max}_counts. margin_rad < 0 clears them (nothing
/// is written; the drives' own limits stay). Throws ConfigError when a limit falls outside
/// the int32 counts of its drive, naming the drive and the figures.
void set_position_limits(canopen::MasterConfig& master, const kin::JointLimits& limits,
                         double margin_rad);

}  // namespace tau::service
