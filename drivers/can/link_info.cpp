#include "tau/can/link_info.hpp"

#include <linux/can/netlink.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <system_error>

namespace tau::can {
namespace {

[[noreturn]] void fail(int error, const std::string& interface, const char* step) {
  throw std::system_error(error, std::generic_category(),
                          "CAN interface '" + interface + "': " + step);
}

constexpr std::size_t align4(std::size_t n) noexcept {
  return (n + 3U) & ~std::size_t{3};
}

/// The attributes (struct rtattr, 4-byte aligned) of one block, one at a time.
class Attributes {
 public:
  explicit Attributes(std::span<const std::byte> block) noexcept : block_(block) {}
  /// The next attribute's type (nesting flag cleared) and payload; false at the end or on a
  /// malformed length.
  bool next(std::uint16_t& type, std::span<const std::byte>& payload) noexcept {
    if (block_.size() < sizeof(rtattr)) return false;
    rtattr a{};
    std::memcpy(&a, block_.data(), sizeof a);
    if (a.rta_len < sizeof(rtattr) || a.rta_len > block_.size()) return false;
    type = static_cast<std::uint16_t>(a.rta_type & NLA_TYPE_MASK);
    payload = block_.subspan(sizeof(rtattr), a.rta_len - sizeof(rtattr));
    const std::size_t step = align4(a.rta_len);
    block_ = step >= block_.size() ? std::span<const std::byte>{} : block_.subspan(step);
    return true;
  }

 private:
  std::span<const std::byte> block_;
};

void parse_link_info(std::span<const std::byte> block, LinkInfo& out) noexcept {
  Attributes attrs(block);
  std::uint16_t type = 0;
  std::span<const std::byte> payload;
  std::span<const std::byte> data;
  while (attrs.next(type, payload)) {
    if (type == IFLA_INFO_KIND) {
      std::size_t n = 0;
      while (n < payload.size() && payload[n] != std::byte{0}) ++n;
      out.kind.assign(reinterpret_cast<const char*>(payload.data()),
                      n);  // NOLINT(cppcoreguidelines-pro-type-reinterpret-cast)
    } else if (type == IFLA_INFO_DATA) {
      data = payload;
    }
  }
  if (out.kind != "can") return;  // IFLA_INFO_DATA is kind-specific
  Attributes can_attrs(data);
  while (can_attrs.next(type, payload)) {
    if (type == IFLA_CAN_BITTIMING && payload.size() >= sizeof(can_bittiming)) {
      can_bittiming bt{};
      std::memcpy(&bt, payload.data(), sizeof bt);
      out.has_bittiming = bt.bitrate != 0;
      out.bitrate = bt.bitrate;
      out.sample_point = bt.sample_point;
    }
  }
}

}  // namespace

bool parse_link_message(std::span<const std::byte> message, LinkInfo& out) noexcept {
  out = LinkInfo{};
  if (message.size() < NLMSG_LENGTH(sizeof(ifinfomsg))) return false;
  nlmsghdr h{};
  std::memcpy(&h, message.data(), sizeof h);
  if (h.nlmsg_type != RTM_NEWLINK || h.nlmsg_len > message.size() ||
      h.nlmsg_len < NLMSG_LENGTH(sizeof(ifinfomsg))) {
    return false;
  }
  ifinfomsg ifi{};
  std::memcpy(&ifi, message.data() + NLMSG_HDRLEN, sizeof ifi);
  out.up = (ifi.ifi_flags & IFF_UP) != 0;
  const std::size_t attrs_at = NLMSG_HDRLEN + align4(sizeof(ifinfomsg));
  Attributes attrs(message.subspan(attrs_at, h.nlmsg_len - attrs_at));
  std::uint16_t type = 0;
  std::span<const std::byte> payload;
  while (attrs.next(type, payload)) {
    if (type == IFLA_LINKINFO) parse_link_info(payload, out);
  }
  return true;
}

LinkInfo read_link_info(const std::string& interface) {
  const unsigned index = ::if_nametoindex(interface.c_str());
  if (index == 0) fail(errno, interface, "no such interface");
  const int fd = ::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (fd < 0) fail(errno, interface, "netlink socket");
  struct Request {
    nlmsghdr header;
    ifinfomsg info;
  } request{};
  request.header.nlmsg_len = sizeof request;
  request.header.nlmsg_type = RTM_GETLINK;
  request.header.nlmsg_flags = NLM_F_REQUEST;
  request.header.nlmsg_seq = 1;
  request.info.ifi_family = AF_UNSPEC;
  request.info.ifi_index = static_cast<int>(index);
  sockaddr_nl kernel{};
  kernel.nl_family = AF_NETLINK;
  if (::sendto(fd, &request, sizeof request, 0,
               reinterpret_cast<const sockaddr*>(
                   &kernel),  // NOLINT(cppcoreguidelines-pro-type-reinterpret-cast)
               sizeof kernel) < 0) {
    const int error = errno;
    ::close(fd);
    fail(error, interface, "netlink RTM_GETLINK");
  }
  alignas(nlmsghdr) std::array<std::byte, 16384> buffer{};
  ssize_t n = 0;
  do {
    n = ::recv(fd, buffer.data(), buffer.size(), 0);
  } while (n < 0 && errno == EINTR);
  const int error = errno;
  ::close(fd);
  if (n < 0) fail(error, interface, "netlink answer");
  const std::span<const std::byte> answer(buffer.data(), static_cast<std::size_t>(n));
  if (answer.size() >= sizeof(nlmsghdr)) {
    nlmsghdr h{};
    std::memcpy(&h, answer.data(), sizeof h);
    if (h.nlmsg_type == NLMSG_ERROR && answer.size() >= NLMSG_LENGTH(sizeof(nlmsgerr))) {
      nlmsgerr e{};
      std::memcpy(&e, answer.data() + NLMSG_HDRLEN, sizeof e);
      fail(-e.error, interface, "netlink RTM_GETLINK");
    }
  }
  LinkInfo info;
  if (!parse_link_message(answer, info)) fail(EPROTO, interface, "netlink answer not understood");
  return info;
}

BitrateCheck check_bitrate(const std::string& interface, const LinkInfo& link,
                           std::uint32_t bitrate) {
  const std::string configured = "[can] bitrate = " + std::to_string(bitrate);
  if (link.kind == "vcan") {
    return {true, interface + " is a virtual CAN interface (vcan): it has no bit timing, so " +
                      configured + " is only used for the bus-load estimate"};
  }
  if (link.kind == "can") {
    if (!link.has_bittiming) {
      return {false, interface + " has no bit timing set (expected " + std::to_string(bitrate) +
                         " bit/s): `ip link set " + interface + " type can bitrate " +
                         std::to_string(bitrate) + "` or BitRate= in its .network file"};
    }
    if (link.bitrate != bitrate) {
      return {false, interface + " runs at " + std::to_string(link.bitrate) + " bit/s but " +
                         configured + ": set the interface's bitrate to the drives' (" +
                         "`ip link set " + interface + " type can bitrate " +
                         std::to_string(bitrate) + "`) or correct the configuration"};
    }
    return {true, interface + " runs at " + std::to_string(link.bitrate) + " bit/s, sample point " +
                      std::to_string(link.sample_point / 10) + "." +
                      std::to_string(link.sample_point % 10) + " %, as configured"};
  }
  return {true, interface + " is a link of kind '" + (link.kind.empty() ? "none" : link.kind) +
                    "': its bitrate cannot be read, so " + configured + " is not checked"};
}

}  // namespace tau::can
