// tau::can link info: the RTM_NEWLINK decoder on made-up kernel answers (a "can" link with bit
// timing, a "vcan" link, malformed ones), the bitrate policy, and one real netlink request
// (loopback, which every machine has; vcan0 is asked in can_endpoint_test, inside the guest).
#include "tau/can/link_info.hpp"

#include <gtest/gtest.h>
#include <linux/can/netlink.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>

#include <cstring>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

namespace {

using namespace tau::can;

// Builds a netlink message byte by byte, with nested attributes.
class Message {
 public:
  Message(std::uint16_t type, unsigned flags) {
    bytes_.resize(NLMSG_HDRLEN);
    ifinfomsg info{};
    info.ifi_flags = flags;
    append(&info, sizeof info);
    header().nlmsg_type = type;
  }
  /// Opens a nested attribute; close() ends the innermost one.
  void open(std::uint16_t type) {
    open_.push_back(bytes_.size());
    rtattr a{0, static_cast<unsigned short>(type | NLA_F_NESTED)};
    append(&a, sizeof a);
  }
  void close() {
    const std::size_t at = open_.back();
    open_.pop_back();
    const auto len = static_cast<unsigned short>(bytes_.size() - at);
    std::memcpy(bytes_.data() + at, &len, sizeof len);
  }
  void attribute(std::uint16_t type, const void* data, std::size_t size) {
    rtattr a{static_cast<unsigned short>(sizeof(rtattr) + size), type};
    append(&a, sizeof a);
    append(data, size);
    bytes_.resize((bytes_.size() + 3U) & ~std::size_t{3});
  }
  void string(std::uint16_t type, const std::string& s) {
    attribute(type, s.c_str(), s.size() + 1);
  }
  std::span<const std::byte> done() {
    header().nlmsg_len = static_cast<std::uint32_t>(bytes_.size());
    return {bytes_.data(), bytes_.size()};
  }
  std::vector<std::byte>& bytes() { return bytes_; }

 private:
  nlmsghdr& header() { return *reinterpret_cast<nlmsghdr*>(bytes_.data()); }  // NOLINT
  void append(const void* data, std::size_t size) {
    const auto* p = static_cast<const std::byte*>(data);
    bytes_.insert(bytes_.end(), p, p + size);
  }
  std::vector<std::byte> bytes_;
  std::vector<std::size_t> open_;
};

Message can_link(std::uint32_t bitrate, std::uint32_t sample_point) {
  Message m(RTM_NEWLINK, IFF_UP);
  m.string(IFLA_IFNAME, "can0");
  m.open(IFLA_LINKINFO);
  m.string(IFLA_INFO_KIND, "can");
  m.open(IFLA_INFO_DATA);
  const std::uint32_t state = CAN_STATE_ERROR_ACTIVE;
  m.attribute(IFLA_CAN_STATE, &state, sizeof state);
  can_bittiming bt{};
  bt.bitrate = bitrate;
  bt.sample_point = sample_point;
  m.attribute(IFLA_CAN_BITTIMING, &bt, sizeof bt);
  m.close();
  m.close();
  return m;
}

TEST(LinkInfo, DecodesTheBitTimingOfACanLink) {
  Message m = can_link(500'000, 875);
  LinkInfo info;
  ASSERT_TRUE(parse_link_message(m.done(), info));
  EXPECT_EQ(info.kind, "can");
  EXPECT_TRUE(info.up);
  EXPECT_TRUE(info.has_bittiming);
  EXPECT_EQ(info.bitrate, 500'000U);
  EXPECT_EQ(info.sample_point, 875U);
}

TEST(LinkInfo, AVcanLinkHasNoBitTiming) {
  Message m(RTM_NEWLINK, 0);
  m.open(IFLA_LINKINFO);
  m.string(IFLA_INFO_KIND, "vcan");
  m.close();
  LinkInfo info;
  ASSERT_TRUE(parse_link_message(m.done(), info));
  EXPECT_EQ(info.kind, "vcan");
  EXPECT_FALSE(info.up);
  EXPECT_FALSE(info.has_bittiming);
}

TEST(LinkInfo, RefusesWhatIsNotALinkAnswerOrIsCut) {
  LinkInfo info;
  Message wrong(RTM_NEWADDR, 0);
  EXPECT_FALSE(parse_link_message(wrong.done(), info));
  Message m = can_link(1'000'000, 800);
  const auto whole = m.done();
  EXPECT_FALSE(parse_link_message(whole.first(10), info));
  // A header claiming more than arrived.
  std::vector<std::byte> cut(whole.begin(), whole.end() - 8);
  EXPECT_FALSE(parse_link_message(cut, info));
  // An attribute whose length runs past the end: the decoder stops, no bit timing is invented.
  Message bad(RTM_NEWLINK, 0);
  bad.open(IFLA_LINKINFO);
  bad.string(IFLA_INFO_KIND, "can");
  bad.close();
  auto& bytes = bad.bytes();
  const unsigned short huge = 0x4000;
  std::memcpy(bytes.data() + NLMSG_HDRLEN + sizeof(ifinfomsg), &huge, sizeof huge);
  ASSERT_TRUE(parse_link_message(bad.done(), info));
  EXPECT_TRUE(info.kind.empty());
  EXPECT_FALSE(info.has_bittiming);
}

TEST(LinkInfo, TheConfiguredBitrateMustBeTheCanLinks) {
  LinkInfo can{"can", true, true, 500'000, 875};
  const BitrateCheck mismatch = check_bitrate("can0", can, 1'000'000);
  EXPECT_FALSE(mismatch.ok);
  EXPECT_NE(mismatch.message.find("can0 runs at 500000 bit/s but [can] bitrate = 1000000"),
            std::string::npos)
      << mismatch.message;
  const BitrateCheck match = check_bitrate("can0", can, 500'000);
  EXPECT_TRUE(match.ok) << match.message;
  EXPECT_NE(match.message.find("sample point 87.5 %"), std::string::npos) << match.message;

  LinkInfo unset{"can", false, false, 0, 0};
  const BitrateCheck none = check_bitrate("can0", unset, 500'000);
  EXPECT_FALSE(none.ok);
  EXPECT_NE(none.message.find("ip link set can0 type can bitrate 500000"), std::string::npos)
      << none.message;

  const BitrateCheck vcan = check_bitrate("vcan0", LinkInfo{"vcan", true, false, 0, 0}, 1'000'000);
  EXPECT_TRUE(vcan.ok);
  EXPECT_NE(vcan.message.find("no bit timing"), std::string::npos) << vcan.message;
  const BitrateCheck other = check_bitrate("x0", LinkInfo{"vxcan", true, false, 0, 0}, 1'000'000);
  EXPECT_TRUE(other.ok);
  EXPECT_NE(other.message.find("not checked"), std::string::npos) << other.message;
}

TEST(LinkInfo, AsksTheKernelAboutARealInterface) {
  const LinkInfo lo = read_link_info("lo");
  EXPECT_TRUE(lo.up);
  EXPECT_TRUE(lo.kind.empty());  // loopback has no IFLA_LINKINFO kind
  EXPECT_FALSE(lo.has_bittiming);
  try {
    (void)read_link_info("nosuchcan7");
    FAIL() << "a missing interface was read";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("'nosuchcan7': no such interface"), std::string::npos)
        << e.what();
  }
}

}  // namespace
