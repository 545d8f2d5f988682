#include "tau/canopen/sdo_error.hpp"

#include <ostream>

#include "hex.hpp"

namespace tau::canopen {

const char* to_string(SdoError::Kind kind) noexcept {
  switch (kind) {
    case SdoError::Kind::kAbort:
      return "abort";
    case SdoError::Kind::kProtocol:
      return "protocol";
    case SdoError::Kind::kTimeout:
      return "timeout";
    case SdoError::Kind::kReadBack:
      return "read-back";
  }
  return "?";
}

std::ostream& operator<<(std::ostream& os, const SdoError& e) {
  using detail::hex;
  os << "node " << static_cast<unsigned>(e.node) << (e.read ? " read " : " write ")
     << hex(e.index, 4) << ":" << hex(e.subindex, 2).substr(2) << " " << to_string(e.kind);
  if (e.kind == SdoError::Kind::kReadBack) {
    return os << " value " << hex(e.value, 8) << " expected " << hex(e.expected, 8) << " mask "
              << hex(e.mask, 8);
  }
  return os << " " << hex(e.abort_code, 8);
}

}  // namespace tau::canopen
