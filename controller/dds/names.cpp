#include "tau/dds/names.hpp"

#include <cstring>

namespace tau::dds {

const char* mode_name(tau_msg_RobotMode mode) noexcept {
  // A newer controller may publish a mode this build's IDL does not name: switch on the wire
  // value as the integer it is (loading it as the enum would be undefined behaviour).
  int value = 0;
  static_assert(sizeof value == sizeof mode);
  std::memcpy(&value, &mode, sizeof value);
  switch (value) {
    case tau_msg_MODE_DISABLED:
      return "disabled";
    case tau_msg_MODE_ENABLING:
      return "enabling";
    case tau_msg_MODE_HOLDING:
      return "holding";
    case tau_msg_MODE_MOVING:
      return "moving";
    case tau_msg_MODE_STOPPING:
      return "stopping";
    case tau_msg_MODE_FAULT:
      return "fault";
  }
  return "unknown";
}

std::optional<tau_msg_RobotMode> mode_from_name(std::string_view name) noexcept {
  for (const tau_msg_RobotMode mode : kRobotModes) {
    if (name == mode_name(mode)) return mode;
  }
  return std::nullopt;
}

const char* mode_names() noexcept {
  return "disabled, enabling, holding, moving, stopping, fault";
}

}  // namespace tau::dds
