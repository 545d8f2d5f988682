#pragma once
// Text commands of the fake drive's control socket and of `tau-fake-drive --inject`.
//
//   fault NODE [CODE] [latched]   Fault with EMCY CODE (hex 0x.... or decimal, default 0x1000);
//                                 "latched": fault reset refused until `clear`
//   no-heartbeat NODE             stop producing heartbeats
//   silence NODE                  stop answering SYNC/PDOs (no TPDOs, RPDOs dropped)
//   ignore-target NODE            hold position, statusword bit 12 = 0
//   delay NODE MS                 delay every frame the drive sends by MS milliseconds
//   malformed NODE                send malformed frames (short TPDOs, 2-byte heartbeats,
//                                 29-bit and RTR frames on the TPDO1 identifier)
//   dropout NODE [MS]             drop off the bus for MS ms (0/omitted: until `clear`), then
//                                 boot up again
//   sto NODE on|off               safe torque off on/off (SafeTorqueOff: power stage off,
//                                 statusword bit 4 low, bit 15 high, enabling refused)
//   clear NODE                    clear every injection (and release STO)
//   status [NODE]                 one line per drive (state, position, counters)
//   help                          this list
// NODE is a node-ID 1..127 or `all`.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "tau/fake/drive.hpp"

namespace tau::fake {

struct ControlCommand {
  enum class Kind : std::uint8_t { kInject, kStatus, kHelp };
  Kind kind = Kind::kHelp;
  std::uint8_t node = 0;  ///< 0 = all
  Injection injection{ClearInjections{}};
};

/// Parses one command line. Throws std::invalid_argument with a message naming the bad word
/// and the expected form.
[[nodiscard]] ControlCommand parse_control_command(std::string_view line);

/// Parses "[NODE:]CODE[,CODE...]" (the value of `tau-fake-drive --stored-error`): EMCY codes
/// 0x0001..0xFFFF (hex 0x.... or decimal) stored by NODE (1..127; omitted or `all`: every
/// node), oldest first. Throws std::invalid_argument naming the bad part.
[[nodiscard]] std::vector<StoredError> parse_stored_errors(std::string_view text);

/// The command list above, one command per line.
[[nodiscard]] std::string_view control_help() noexcept;

/// Short text for an injection ("fault 0x5530 latched", "delay 20 ms", ...).
[[nodiscard]] std::string describe(const Injection& injection);

}  // namespace tau::fake
