// tau::can::Endpoint on a real vcan interface (run through tools/vcan-run): filters, error
// frames, the link kind (rtnetlink), kernel timestamps, the SO_RXQ_OVFL drop counter and TX-full handling.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <span>
#include <string>
#include <vector>

#include "tau/can/link_info.hpp"
#include "tau/can/socketcan.hpp"

namespace {

using namespace tau::can;

std::string interface_name() {
  const char* env = std::getenv("TAU_CAN_IFACE");
  return env != nullptr ? env : "vcan0";
}

EndpointConfig config_with(std::initializer_list<canid_t> ids) {
  EndpointConfig c;
  c.interface = interface_name();
  for (canid_t id : ids) c.filters.push_back(exact_sff(id));
  return c;
}

can_frame data_frame(canid_t id, unsigned char first, unsigned char len = 2) {
  can_frame f{};
  f.can_id = id;
  f.len = len;
  f.data[0] = first;
  return f;
}

can_frame error_frame(canid_t classes, unsigned crtl = 0) {
  can_frame f{};
  f.can_id = CAN_ERR_FLAG | classes;
  f.len = CAN_ERR_DLC;
  f.data[1] = static_cast<__u8>(crtl);
  return f;
}

// Reads the next frame, waiting up to 1 s.
RxStatus next(Endpoint& ep, RxFrame& out) {
  for (int i = 0; i < 2; ++i) {
    const RxStatus s = ep.receive(out);
    if (s != RxStatus::kNone) return s;
    ep.wait_readable(1000);
  }
  return ep.receive(out);
}

int run(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }

TEST(Endpoint, OpeningAMissingInterfaceNamesIt) {
  EndpointConfig c;
  c.interface = "nosuchcan7";
  try {
    Endpoint sut(c);
    FAIL() << "opening a missing interface must throw";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("nosuchcan7"), std::string::npos) << e.what();
  }
}

// The kernel's own word on the interface (rtnetlink): a vcan link, which has no bit timing, so
// the configured bitrate is accepted and said to be an estimate's only.
TEST(Endpoint, TheInterfaceIsAVcanLinkWithoutBitTiming) {
  const LinkInfo link = read_link_info(interface_name());
  EXPECT_EQ(link.kind, "vcan");
  EXPECT_TRUE(link.up);
  EXPECT_FALSE(link.has_bittiming);
  const BitrateCheck check = check_bitrate(interface_name(), link, 1'000'000);
  EXPECT_TRUE(check.ok);
  EXPECT_NE(check.message.find("virtual CAN interface (vcan): it has no bit timing"),
            std::string::npos)
      << check.message;
}

TEST(Endpoint, ReceiveIsNonBlockingWhenEmpty) {
  Endpoint sut(config_with({0x181}));
  RxFrame f{};
  EXPECT_EQ(sut.receive(f), RxStatus::kNone);
  EXPECT_EQ(sut.stats().rx_frames, 0U);
}

TEST(Endpoint, FiltersPassOnlyConfiguredIdsWithTimestamps) {
  Endpoint tx(config_with({}));
  Endpoint sut(config_with({0x181, 0x701}));
  timespec before{};
  clock_gettime(CLOCK_REALTIME, &before);
  ASSERT_EQ(tx.send(data_frame(0x182, 1)), TxStatus::kSent);
  ASSERT_EQ(tx.send(data_frame(0x181 | CAN_EFF_FLAG, 2)), TxStatus::kSent);
  ASSERT_EQ(tx.send(data_frame(0x181, 3)), TxStatus::kSent);
  ASSERT_EQ(tx.send(data_frame(0x701, 4, 1)), TxStatus::kSent);
  EXPECT_EQ(tx.stats().tx_frames, 4U);

  RxFrame f{};
  ASSERT_EQ(next(sut, f), RxStatus::kData);
  EXPECT_EQ(f.frame.can_id, 0x181U);
  EXPECT_EQ(f.frame.data[0], 3);
  const std::int64_t before_ns =
      static_cast<std::int64_t>(before.tv_sec) * 1'000'000'000 + before.tv_nsec;
  EXPECT_GE(f.timestamp_ns, before_ns);
  EXPECT_LT(f.timestamp_ns, before_ns + 5'000'000'000);
  ASSERT_EQ(next(sut, f), RxStatus::kData);
  EXPECT_EQ(f.frame.can_id, 0x701U);
  EXPECT_EQ(sut.receive(f), RxStatus::kNone);
  EXPECT_EQ(sut.stats().rx_frames, 2U);
}

TEST(Endpoint, BatchesSendAndReceiveManyFramesInOrderWithTimestamps) {
  Endpoint tx(config_with({}));
  EndpointConfig rc = config_with({});
  rc.receive_buffer_bytes = 1 << 20;
  rc.error_mask = CAN_ERR_CRTL;
  Endpoint sut(rc);
  std::vector<RxFrame> none(4);
  EXPECT_EQ(sut.receive_batch(none), 0U) << "nothing queued: returns at once";

  // 150 frames: more than one sendmmsg/recvmmsg batch (64), an error frame in the middle.
  std::vector<can_frame> frames;
  for (int i = 0; i < 150; ++i) frames.push_back(data_frame(0x181 + i % 3, static_cast<unsigned char>(i)));
  timespec before{};
  clock_gettime(CLOCK_REALTIME, &before);
  ASSERT_EQ(tx.send_batch(std::span<const can_frame>(frames.data(), 100)), 100U);
  ASSERT_EQ(tx.send(error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING)), TxStatus::kSent);
  ASSERT_EQ(tx.send_batch(std::span<const can_frame>(frames.data() + 100, 50)), 50U);
  EXPECT_EQ(tx.stats().tx_frames, 151U);
  EXPECT_EQ(tx.stats().tx_dropped, 0U);

  std::vector<RxFrame> got;
  std::vector<RxFrame> buffer(70);  // not a multiple of the batch: partial calls too
  for (int tries = 0; tries < 50 && got.size() < frames.size(); ++tries) {
    const std::size_t n = sut.receive_batch(buffer);
    got.insert(got.end(), buffer.begin(), buffer.begin() + static_cast<std::ptrdiff_t>(n));
    if (n == 0) sut.wait_readable(100);
  }
  ASSERT_EQ(got.size(), frames.size());
  const std::int64_t before_ns =
      static_cast<std::int64_t>(before.tv_sec) * 1'000'000'000 + before.tv_nsec;
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].frame.can_id, frames[i].can_id) << i;
    EXPECT_EQ(got[i].frame.data[0], frames[i].data[0]) << i;
    EXPECT_GE(got[i].timestamp_ns, before_ns) << i;
  }
  EXPECT_EQ(sut.stats().rx_frames, 150U);
  EXPECT_EQ(sut.stats().rx_error_frames, 1U) << "the error frame is decoded, not returned";
  EXPECT_EQ(sut.state(), ControllerState::kErrorWarning);
  EXPECT_EQ(sut.receive_batch(buffer), 0U);
}

TEST(Endpoint, LoopbackReachesOtherSocketsButNotItself) {
  Endpoint sut(config_with({0x201}));
  Endpoint other(config_with({0x201}));
  ASSERT_EQ(sut.send(data_frame(0x201, 9)), TxStatus::kSent);
  RxFrame f{};
  ASSERT_EQ(next(other, f), RxStatus::kData);
  EXPECT_EQ(f.frame.data[0], 9);
  EXPECT_EQ(sut.receive(f), RxStatus::kNone);
}

TEST(Endpoint, ErrorFramesAreDecodedIntoTheControllerState) {
  Endpoint injector(config_with({}));
  EndpointConfig no_errors = config_with({0x181});
  no_errors.error_mask = 0;
  Endpoint deaf(no_errors);
  Endpoint sut(config_with({0x181}));
  ASSERT_EQ(sut.state(), ControllerState::kErrorActive);
  RxFrame f{};

  ASSERT_EQ(injector.send(error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_WARNING)), TxStatus::kSent);
  ASSERT_EQ(next(sut, f), RxStatus::kError);
  EXPECT_EQ(sut.state(), ControllerState::kErrorWarning);
  ASSERT_EQ(injector.send(error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE)), TxStatus::kSent);
  ASSERT_EQ(next(sut, f), RxStatus::kError);
  EXPECT_EQ(sut.state(), ControllerState::kErrorPassive);
  ASSERT_EQ(injector.send(error_frame(CAN_ERR_BUSOFF)), TxStatus::kSent);
  ASSERT_EQ(next(sut, f), RxStatus::kError);
  EXPECT_EQ(sut.state(), ControllerState::kBusOff);
  EXPECT_TRUE(sut.last_error().bus_off);
  ASSERT_EQ(injector.send(error_frame(CAN_ERR_RESTARTED)), TxStatus::kSent);
  ASSERT_EQ(next(sut, f), RxStatus::kError);
  EXPECT_EQ(sut.state(), ControllerState::kErrorActive);
  EXPECT_TRUE(sut.last_error().restarted);
  EXPECT_EQ(sut.stats().rx_error_frames, 4U);
  // Lost arbitration is not subscribed by default.
  ASSERT_EQ(injector.send(error_frame(CAN_ERR_LOSTARB)), TxStatus::kSent);
  ASSERT_EQ(injector.send(data_frame(0x181, 1)), TxStatus::kSent);
  ASSERT_EQ(next(sut, f), RxStatus::kData);
  EXPECT_EQ(sut.stats().rx_error_frames, 4U);
  // A socket with error mask 0 sees none of them.
  ASSERT_EQ(next(deaf, f), RxStatus::kData);
  EXPECT_EQ(f.frame.can_id, 0x181U);
  EXPECT_EQ(deaf.stats().rx_error_frames, 0U);
}

TEST(Endpoint, KernelDropsAreCountedThroughRxqOvfl) {
  EndpointConfig small = config_with({0x181});
  small.receive_buffer_bytes = 1;  // the kernel rounds up to its minimum (a few frames)
  Endpoint sut(small);
  Endpoint tx(config_with({}));
  int sent = 0;
  for (int i = 0; i < 2000; ++i) {
    if (tx.send(data_frame(0x181, static_cast<unsigned char>(i))) == TxStatus::kSent) ++sent;
  }
  ASSERT_GT(sent, 100);
  RxFrame f{};
  int received = 0;
  while (sut.receive(f) == RxStatus::kData) ++received;
  ASSERT_LT(received, sent) << "the receive buffer should have overflowed";
  // The drop count is carried by frames queued after the drops.
  ASSERT_EQ(tx.send(data_frame(0x181, 0xEE)), TxStatus::kSent);
  ASSERT_EQ(next(sut, f), RxStatus::kData);
  EXPECT_EQ(f.frame.data[0], 0xEE);
  EXPECT_EQ(sut.stats().rx_kernel_drops, static_cast<std::uint32_t>(sent - received));
}

TEST(Endpoint, FullTxQueueDropsAndCountsWithoutBlocking) {
  // A plug qdisc holds every frame: the queue fills and the kernel answers ENOBUFS (or the
  // socket EAGAIN once its send buffer is full). vcan itself never pushes back (§4.5).
  const std::string dev = interface_name();
  if (run("tc qdisc add dev " + dev + " root plug limit 2000") != 0) {
    run("modprobe sch_plug");  // vcan-run puts the guest kernel's modules where modprobe looks
    ASSERT_EQ(run("tc qdisc add dev " + dev + " root plug limit 2000"), 0)
        << "cannot install a plug qdisc on " << dev << " (needs root and sch_plug)";
  }
  Endpoint sut(config_with({}));
  int sent = 0;
  int dropped = 0;
  for (int i = 0; i < 500; ++i) {
    const TxStatus s = sut.send(data_frame(0x201, static_cast<unsigned char>(i), 6));
    if (s == TxStatus::kSent) ++sent;
    if (s == TxStatus::kDropped) ++dropped;
  }
  const EndpointStats stats = sut.stats();
  run("tc qdisc del dev " + dev + " root");
  EXPECT_GT(sent, 0);
  EXPECT_GT(dropped, 0);
  EXPECT_EQ(stats.tx_dropped, static_cast<std::uint64_t>(dropped));
  EXPECT_EQ(stats.tx_frames, static_cast<std::uint64_t>(sent));
  EXPECT_EQ(stats.tx_consecutive_drops, static_cast<std::uint32_t>(500 - sent));
  EXPECT_TRUE(stats.last_errno == ENOBUFS || stats.last_errno == EAGAIN) << stats.last_errno;
  // With the queue free again the next send succeeds and resets the consecutive count.
  EXPECT_EQ(sut.send(data_frame(0x201, 1, 6)), TxStatus::kSent);
  EXPECT_EQ(sut.consecutive_tx_drops(), 0U);
}

TEST(Endpoint, FullTxQueueDropsAndCountsEachFrameOfABatch) {
  const std::string dev = interface_name();
  if (run("tc qdisc add dev " + dev + " root plug limit 2000") != 0) {
    run("modprobe sch_plug");  // vcan-run puts the guest kernel's modules where modprobe looks
    ASSERT_EQ(run("tc qdisc add dev " + dev + " root plug limit 2000"), 0)
        << "cannot install a plug qdisc on " << dev << " (needs root and sch_plug)";
  }
  Endpoint sut(config_with({}));
  const std::vector<can_frame> frames(500, data_frame(0x201, 7, 6));
  const std::size_t sent = sut.send_batch(frames);
  const EndpointStats stats = sut.stats();
  run("tc qdisc del dev " + dev + " root");
  EXPECT_GT(sent, 0U);
  EXPECT_LT(sent, frames.size()) << "the plugged queue must refuse some";
  EXPECT_EQ(stats.tx_frames, sent);
  EXPECT_EQ(stats.tx_dropped, frames.size() - sent) << "every refused frame counted once";
  EXPECT_TRUE(stats.last_errno == ENOBUFS || stats.last_errno == EAGAIN) << stats.last_errno;
  EXPECT_GT(stats.tx_consecutive_drops, 0U);
  EXPECT_EQ(sut.send_batch(std::span<const can_frame>(frames.data(), 3)), 3U);
  EXPECT_EQ(sut.consecutive_tx_drops(), 0U);
}

TEST(Endpoint, InterfaceDownFailsTheSendAndCountsIt) {
  const std::string dev = interface_name();
  Endpoint sut(config_with({}));
  ASSERT_EQ(run("ip link set " + dev + " down"), 0);
  const TxStatus s1 = sut.send(data_frame(0x201, 1, 6));
  const TxStatus s2 = sut.send(data_frame(0x201, 2, 6));
  ASSERT_EQ(run("ip link set " + dev + " up"), 0);
  EXPECT_EQ(s1, TxStatus::kFailed);
  EXPECT_EQ(s2, TxStatus::kFailed);
  EXPECT_EQ(sut.stats().tx_failures, 2U);
  EXPECT_EQ(sut.consecutive_tx_drops(), 2U);
  EXPECT_EQ(sut.stats().last_errno, ENETDOWN);
  EXPECT_EQ(sut.send(data_frame(0x201, 3, 6)), TxStatus::kSent);
}

}  // namespace
