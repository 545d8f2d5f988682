// First real SocketCAN test: two raw CAN sockets on a vcan interface (created by
// tools/vcan-run, on the host or inside User-Mode Linux). Fails, never skips, without vcan.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

std::string interface_name() {
  const char* env = std::getenv("TAU_CAN_IFACE");
  return env != nullptr ? env : "vcan0";
}

class RawSocket {
 public:
  explicit RawSocket(const std::string& ifname) {
    fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd_ < 0) {
      error_ = std::string("socket(PF_CAN): ") + std::strerror(errno);
      return;
    }
    const unsigned index = ::if_nametoindex(ifname.c_str());
    if (index == 0) {
      error_ = "no CAN interface '" + ifname + "' (run under tools/vcan-run)";
      return;
    }
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(index);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      error_ = std::string("bind: ") + std::strerror(errno);
    }
  }
  ~RawSocket() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;

  [[nodiscard]] int fd() const { return fd_; }
  [[nodiscard]] const std::string& error() const { return error_; }

 private:
  int fd_ = -1;
  std::string error_;
};

bool wait_readable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) == 1 && (p.revents & POLLIN) != 0;
}

can_frame make_frame(canid_t id, std::initializer_list<unsigned char> data) {
  can_frame f{};
  f.can_id = id;
  f.len = static_cast<__u8>(data.size());
  std::size_t i = 0;
  for (unsigned char b : data) f.data[i++] = b;
  return f;
}

class SocketCanRaw : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(tx_.error().empty()) << tx_.error();
    ASSERT_TRUE(rx_.error().empty()) << rx_.error();
    // Receive exactly 11-bit ID 0x181 (a TPDO1 of node 1); exact match incl. EFF/RTR bits.
    can_filter filter{0x181, CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_SFF_MASK};
    ASSERT_EQ(::setsockopt(rx_.fd(), SOL_CAN_RAW, CAN_RAW_FILTER, &filter, sizeof filter), 0)
        << std::strerror(errno);
    can_err_mask_t err_mask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF |
                              CAN_ERR_RESTARTED | CAN_ERR_ACK;
    ASSERT_EQ(::setsockopt(rx_.fd(), SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask),
              0)
        << std::strerror(errno);
  }

  RawSocket tx_{interface_name()};
  RawSocket rx_{interface_name()};
};

TEST_F(SocketCanRaw, SocketsAreNonBlocking) {
  EXPECT_NE(::fcntl(rx_.fd(), F_GETFL) & O_NONBLOCK, 0);
  can_frame f{};
  errno = 0;
  EXPECT_EQ(::read(rx_.fd(), &f, sizeof f), -1);
  EXPECT_TRUE(errno == EAGAIN || errno == EWOULDBLOCK) << std::strerror(errno);
}

TEST_F(SocketCanRaw, FrameInsideFilterArrivesIntact) {
  const can_frame sent = make_frame(0x181, {0x37, 0x12, 0x78, 0x56, 0x34, 0x12});
  ASSERT_EQ(::write(tx_.fd(), &sent, sizeof sent), static_cast<ssize_t>(sizeof sent))
      << std::strerror(errno);
  ASSERT_TRUE(wait_readable(rx_.fd(), 1000)) << "frame 0x181 not received within 1 s";
  can_frame got{};
  ASSERT_EQ(::read(rx_.fd(), &got, sizeof got), static_cast<ssize_t>(sizeof got));
  EXPECT_EQ(got.can_id, 0x181U);
  ASSERT_EQ(got.len, 6);
  EXPECT_EQ(std::memcmp(got.data, sent.data, 6), 0);
}

TEST_F(SocketCanRaw, FrameOutsideFilterIsNotReceived) {
  // 0x182 differs in one ID bit; 0x181 with the EFF flag is a different (29-bit) identifier.
  const can_frame other_node = make_frame(0x182, {1, 2});
  const can_frame extended = make_frame(0x181 | CAN_EFF_FLAG, {3, 4});
  const can_frame marker = make_frame(0x181, {0xAA});
  ASSERT_EQ(::write(tx_.fd(), &other_node, sizeof other_node), static_cast<ssize_t>(sizeof(can_frame)));
  ASSERT_EQ(::write(tx_.fd(), &extended, sizeof extended), static_cast<ssize_t>(sizeof(can_frame)));
  ASSERT_EQ(::write(tx_.fd(), &marker, sizeof marker), static_cast<ssize_t>(sizeof(can_frame)));
  // Frames are delivered in order, so once the marker is in, the filtered ones would be too.
  ASSERT_TRUE(wait_readable(rx_.fd(), 1000));
  can_frame got{};
  ASSERT_EQ(::read(rx_.fd(), &got, sizeof got), static_cast<ssize_t>(sizeof got));
  EXPECT_EQ(got.can_id, 0x181U);
  EXPECT_EQ(got.data[0], 0xAA);
  EXPECT_FALSE(wait_readable(rx_.fd(), 100)) << "a frame outside the filter was received";
}

TEST_F(SocketCanRaw, SenderDoesNotSeeItsOwnFramesByDefault) {
  RawSocket self{interface_name()};
  ASSERT_TRUE(self.error().empty()) << self.error();
  const can_frame f = make_frame(0x181, {9});
  ASSERT_EQ(::write(self.fd(), &f, sizeof f), static_cast<ssize_t>(sizeof f));
  ASSERT_TRUE(wait_readable(rx_.fd(), 1000)) << "loopback to other sockets must be on";
  EXPECT_FALSE(wait_readable(self.fd(), 100)) << "CAN_RAW_RECV_OWN_MSGS should be off";
}

TEST_F(SocketCanRaw, ManyFramesWithoutBlockingOrLoss) {
  constexpr int kFrames = 200;
  int sent = 0;
  for (int i = 0; i < kFrames; ++i) {
    const can_frame f = make_frame(0x181, {static_cast<unsigned char>(i)});
    if (::write(tx_.fd(), &f, sizeof f) == static_cast<ssize_t>(sizeof f)) ++sent;
  }
  EXPECT_EQ(sent, kFrames);
  int received = 0;
  while (received < sent && wait_readable(rx_.fd(), 500)) {
    can_frame got{};
    while (::read(rx_.fd(), &got, sizeof got) == static_cast<ssize_t>(sizeof got)) {
      EXPECT_EQ(got.data[0], static_cast<unsigned char>(received));
      ++received;
    }
  }
  EXPECT_EQ(received, sent);
}

}  // namespace
