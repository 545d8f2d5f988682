#pragma once
// What the kernel says of a CAN interface (rtnetlink RTM_GETLINK): its link kind ("can" for a
// real controller, "vcan" for a virtual one) and, for a real one, the bit timing it was given
// (`ip link set can0 type can bitrate 1000000`, or systemd-networkd's [CAN] BitRate=). The
// service compares that bitrate with its configuration before it talks to the drives: a
// mismatch is refused, since the bus-load estimate and the SYNC budget rest on it. vcan has no
// bit timing at all; then the configured bitrate only feeds the estimate (said, not refused).
// Off the real-time path.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace tau::can {

struct LinkInfo {
  std::string kind;                ///< IFLA_INFO_KIND: "can", "vcan", ...; empty when none
  bool up = false;                 ///< IFF_UP
  bool has_bittiming = false;      ///< IFLA_CAN_BITTIMING present (a "can" link)
  std::uint32_t bitrate = 0;       ///< [bit/s], when has_bittiming
  std::uint32_t sample_point = 0;  ///< [tenths of a percent], when has_bittiming
};

/// Asks the kernel about `interface`. Throws std::system_error naming the interface and the
/// step (no such interface, netlink refused).
[[nodiscard]] LinkInfo read_link_info(const std::string& interface);

/// Decodes one RTM_NEWLINK answer (a netlink message, header included); false when `message`
/// is not one or is malformed. read_link_info() uses it; the tests feed it made-up answers.
[[nodiscard]] bool parse_link_message(std::span<const std::byte> message, LinkInfo& out) noexcept;

struct BitrateCheck {
  bool ok = false;
  std::string message;  ///< what was found, and when not ok the fix
};
/// The configured `bitrate` against `link`: a "can" link must have bit timing with that
/// bitrate; "vcan" is accepted (it has none); any other kind is accepted with a note that it
/// could not be checked.
[[nodiscard]] BitrateCheck check_bitrate(const std::string& interface, const LinkInfo& link,
                                         std::uint32_t bitrate);

}  // namespace tau::can
