// The stop categories' checks; the table itself is in the header (tau/loop/stops.hpp).
#include "tau/loop/stops.hpp"

#include <bit>
#include <stdexcept>
#include <string>

namespace tau::loop {

std::string allowed_categories(std::uint8_t allowed) {
  std::string out;
  int left = std::popcount(static_cast<unsigned>(allowed & 0b111U));
  for (unsigned c = 0; c < 3; ++c) {
    if ((allowed >> c & 1U) == 0) continue;
    out += std::to_string(c);
    --left;
    if (left > 1) out += ", ";
    if (left == 1) out += " or ";
  }
  return out;
}

bool find_stop_cause(std::string_view key, StopCause& out) noexcept {
  for (const StopRule& r : kStopRules) {
    if (key == r.key) {
      out = r.cause;
      return true;
    }
  }
  return false;
}

void validate(const StopCategories& stops) {
  for (const StopRule& r : kStopRules) {
    const StopCategory c = stops[r.cause];
    if (static_cast<unsigned>(c) > 2 || !stop_allowed(r.cause, c)) {
      throw std::invalid_argument("[stops] " + std::string(r.key) + " = " +
                                  std::to_string(static_cast<unsigned>(c)) + ": must be " +
                                  allowed_categories(r.allowed) + " (" + r.why + ")");
    }
  }
}

}  // namespace tau::loop
