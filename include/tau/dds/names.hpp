#pragma once
// Names of the IDL's enumerated values (idl/tau.idl: MODE_*, COMMAND_*, EVENT_*) for tools and
// logs: one place that spells them, so tau-cell's text, JSON and `wait MODE` agree with the
// loop's Mode names (tau/loop/controller.hpp). The wire carries them as longs; a value this
// build does not name is "unknown".
#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "tau.h"  // generated from idl/tau.idl

namespace tau::dds {

/// Every robot mode of the IDL, in the IDL's order.
inline constexpr std::array<std::int32_t, 8> kRobotModes = {
    tau_msg_MODE_DISABLED, tau_msg_MODE_ENABLING, tau_msg_MODE_HOLDING,
    tau_msg_MODE_MOVING,   tau_msg_MODE_STOPPING, tau_msg_MODE_FAULT,
    tau_msg_MODE_JOGGING,  tau_msg_MODE_STREAMING};

/// Lower-case name of a mode ("disabled", ..., "streaming"); "unknown" for another value (e.g. a
/// sample from a newer controller). Static storage.
[[nodiscard]] const char* mode_name(std::int32_t mode) noexcept;

/// The mode whose mode_name() is `name`, or nullopt.
[[nodiscard]] std::optional<std::int32_t> mode_from_name(std::string_view name) noexcept;

/// "disabled, enabling, ...": the names for help and errors.
[[nodiscard]] const char* mode_names() noexcept;

/// Lower-case name of a command kind ("enable", "move_to", ...), "unknown" otherwise.
[[nodiscard]] const char* command_name(std::int32_t kind) noexcept;

/// Lower-case name of an event kind ("mode", "fault", ...), "unknown" otherwise.
[[nodiscard]] const char* event_name(std::int32_t kind) noexcept;

}  // namespace tau::dds
