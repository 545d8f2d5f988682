#pragma once
// Names of the IDL's enum values (idl/tau.idl) for tools and logs: one place that spells a robot
// mode, so tau-cell's text, JSON and `wait MODE` agree with the loop's Mode names
// (tau/loop/controller.hpp: disabled, enabling, holding, moving, stopping, fault).
#include <array>
#include <optional>
#include <string_view>

#include "tau.h"  // generated from idl/tau.idl

namespace tau::dds {

/// Every robot mode of the IDL, in the IDL's order.
inline constexpr std::array<tau_msg_RobotMode, 6> kRobotModes = {
    tau_msg_MODE_DISABLED, tau_msg_MODE_ENABLING, tau_msg_MODE_HOLDING,
    tau_msg_MODE_MOVING,   tau_msg_MODE_STOPPING, tau_msg_MODE_FAULT};

/// Lower-case name of a mode ("disabled", ..., "fault"); "unknown" for a value outside the enum
/// (e.g. a sample from a newer controller). Static storage.
[[nodiscard]] const char* mode_name(tau_msg_RobotMode mode) noexcept;

/// The mode whose mode_name() is `name`, or nullopt.
[[nodiscard]] std::optional<tau_msg_RobotMode> mode_from_name(std::string_view name) noexcept;

/// "disabled, enabling, holding, moving, stopping, fault": the names for help and errors.
[[nodiscard]] const char* mode_names() noexcept;

}  // namespace tau::dds
