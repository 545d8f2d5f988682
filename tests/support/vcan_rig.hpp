#pragma once
// What the vcan tests that drive the master cycle by cycle share: the interface they run on
// (TAU_CAN_IFACE from tools/vcan-run, else vcan0) and the monotonic clock they pace it with.
#include <time.h>

#include <cstdint>
#include <cstdlib>
#include <string>

namespace tau::test {

inline std::string vcan_interface() {
  const char* env = std::getenv("TAU_CAN_IFACE");
  return env != nullptr ? env : "vcan0";
}

inline std::int64_t monotonic_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

/// Sleeps to the absolute CLOCK_MONOTONIC time `t_ns` (again after a signal).
inline void sleep_until_ns(std::int64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1'000'000'000), static_cast<long>(t_ns % 1'000'000'000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

}  // namespace tau::test
