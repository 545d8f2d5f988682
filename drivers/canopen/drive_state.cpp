#include "tau/canopen/drive_state.hpp"

#include <cstdio>

namespace tau::canopen {

std::size_t describe_faults(std::uint32_t faults, char* buffer, std::size_t size) noexcept {
  static constexpr struct {
    std::uint32_t bit;
    const char* name;
  } kNames[] = {
      {kFaultDrive, "drive fault"},           {kFaultEmcy, "EMCY"},
      {kFaultHeartbeat, "heartbeat lost"},     {kFaultSilent, "TPDO silent"},
      {kFaultFollowingError, "following error"}, {kFaultNmtState, "not operational"},
      {kFaultRemoteReset, "drive reset"},      {kFaultConfig, "configuration failed"},
      {kFaultBus, "bus"},                      {kFaultNotFollowing, "target ignored"},
  };
  if (size == 0) return 0;
  buffer[0] = '\0';
  std::size_t used = 0;
  for (const auto& n : kNames) {
    if ((faults & n.bit) == 0) continue;
    const int w = std::snprintf(buffer + used, size - used, "%s%s", used == 0 ? "" : ", ", n.name);
    if (w < 0) break;
    used += static_cast<std::size_t>(w);
    if (used >= size) {
      used = size - 1;
      break;
    }
  }
  return used;
}

}  // namespace tau::canopen
