#pragma once
// Private to drivers/canopen: object indices and codes in messages, "0x6065", "0x06090011".
#include <cstdint>
#include <cstdio>
#include <string>

namespace tau::canopen::detail {

[[nodiscard]] inline std::string hex(std::uint32_t v, int digits) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*X", digits, v);
  return b;
}

}  // namespace tau::canopen::detail
