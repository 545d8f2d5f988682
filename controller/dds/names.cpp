#include "tau/dds/names.hpp"

namespace tau::dds {

const char* mode_name(std::int32_t mode) noexcept {
  switch (mode) {
    case tau_msg_MODE_DISABLED: return "disabled";
    case tau_msg_MODE_ENABLING: return "enabling";
    case tau_msg_MODE_HOLDING: return "holding";
    case tau_msg_MODE_MOVING: return "moving";
    case tau_msg_MODE_STOPPING: return "stopping";
    case tau_msg_MODE_FAULT: return "fault";
    case tau_msg_MODE_JOGGING: return "jogging";
    case tau_msg_MODE_STREAMING: return "streaming";
    default: return "unknown";
  }
}

std::optional<std::int32_t> mode_from_name(std::string_view name) noexcept {
  for (const std::int32_t mode : kRobotModes) {
    if (name == mode_name(mode)) return mode;
  }
  return std::nullopt;
}

const char* mode_names() noexcept {
  return "disabled, enabling, holding, moving, stopping, fault, jogging, streaming";
}

const char* command_name(std::int32_t kind) noexcept {
  switch (kind) {
    case tau_msg_COMMAND_ENABLE: return "enable";
    case tau_msg_COMMAND_DISABLE: return "disable";
    case tau_msg_COMMAND_MOVE_TO: return "move_to";
    case tau_msg_COMMAND_STOP: return "stop";
    case tau_msg_COMMAND_FAULT_RESET: return "fault_reset";
    case tau_msg_COMMAND_MOVE_JOINTS: return "move_joints";
    case tau_msg_COMMAND_JOG: return "jog";
    case tau_msg_COMMAND_STREAM_START: return "stream_start";
    case tau_msg_COMMAND_STREAM_STOP: return "stream_stop";
    case tau_msg_COMMAND_SET_OVERRIDE: return "set_override";
    case tau_msg_COMMAND_CANCEL: return "cancel";
    case tau_msg_COMMAND_DUMP:
      return "dump";
    default: return "unknown";
  }
}

const char* event_name(std::int32_t kind) noexcept {
  switch (kind) {
    case tau_msg_EVENT_MODE: return "mode";
    case tau_msg_EVENT_FAULT: return "fault";
    case tau_msg_EVENT_FAULT_CLEARED: return "fault_cleared";
    case tau_msg_EVENT_REJECTED: return "rejected";
    case tau_msg_EVENT_MOVE_DONE: return "move_done";
    case tau_msg_EVENT_MOVE_CANCELLED: return "move_cancelled";
    case tau_msg_EVENT_LINK_LOST: return "link_lost";
    case tau_msg_EVENT_STREAM_ENDED: return "stream_ended";
    case tau_msg_EVENT_STOP: return "stop";
    case tau_msg_EVENT_RECORDING:
      return "recording";
    default: return "unknown";
  }
}

}  // namespace tau::dds
