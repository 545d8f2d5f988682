// The in-memory CAN bus on its own: frames keep their order in both directions, a full ring is a
// TX drop counted as a full socket queue is (and an RX overflow on the way back), each side's
// wake-up works, and the master's send()/receive() allocate nothing. Two threads at the end: one
// producer and one consumer per ring, as the master and the fake drive runner use it.
#include "tau/canopen/mem_bus.hpp"

#include <gtest/gtest.h>
#include <poll.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <stdexcept>
#include <thread>

#include "support/alloc_counter.hpp"

namespace {

using tau::can::RxFrame;
using tau::can::RxStatus;
using tau::can::TxStatus;
using tau::canopen::FrameRing;
using tau::canopen::MemBus;
using tau::canopen::MemChannel;

can_frame frame(canid_t id, std::uint8_t tag) {
  can_frame f{};
  f.can_id = id;
  f.len = 1;
  f.data[0] = tag;
  return f;
}

bool readable(int fd) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, 0) == 1;
}

TEST(MemBusName, MemPrefixSelectsTheInMemoryBus) {
  EXPECT_TRUE(tau::canopen::is_mem_bus("mem:cell"));
  EXPECT_TRUE(tau::canopen::is_mem_bus("mem:"));
  EXPECT_FALSE(tau::canopen::is_mem_bus("vcan0"));
  EXPECT_FALSE(tau::canopen::is_mem_bus("memx"));
  EXPECT_THROW(MemBus(""), std::invalid_argument);
}

TEST(FrameRing, RoundsUpToAPowerOfTwoAndKeepsOrder) {
  FrameRing sut(5);
  ASSERT_EQ(sut.capacity(), 8U);
  for (std::uint8_t i = 0; i < 8; ++i) ASSERT_TRUE(sut.push(RxFrame{frame(0x100, i), i}));
  EXPECT_FALSE(sut.push(RxFrame{frame(0x100, 99), 0}));  // full: nothing overwritten
  RxFrame out{};
  for (std::uint8_t i = 0; i < 8; ++i) {
    ASSERT_TRUE(sut.pop(out));
    EXPECT_EQ(out.frame.data[0], i);
  }
  EXPECT_FALSE(sut.pop(out));
}

TEST(MemChannel, FramesArriveInOrderBothWays) {
  auto bus = std::make_shared<MemBus>("t", 16);
  MemChannel sut(bus);
  for (std::uint8_t i = 0; i < 10; ++i) ASSERT_EQ(sut.send(frame(0x201, i)), TxStatus::kSent);
  std::array<RxFrame, 16> in{};
  ASSERT_EQ(bus->drive_receive_batch(in), 10U);
  for (std::uint8_t i = 0; i < 10; ++i) EXPECT_EQ(in[i].frame.data[0], i);

  std::array<can_frame, 6> replies{};
  for (std::uint8_t i = 0; i < 6; ++i) replies[i] = frame(0x181 + i, i);
  ASSERT_EQ(bus->drive_send_batch(replies), 6U);
  RxFrame rx{};
  for (std::uint8_t i = 0; i < 6; ++i) {
    ASSERT_EQ(sut.receive(rx), RxStatus::kData);
    EXPECT_EQ(rx.frame.can_id, 0x181U + i);
    EXPECT_GT(rx.timestamp_ns, 0);  // stamped as the kernel would (CLOCK_REALTIME)
  }
  EXPECT_EQ(sut.receive(rx), RxStatus::kNone);
  EXPECT_EQ(sut.stats().tx_frames, 10U);
  EXPECT_EQ(sut.stats().rx_frames, 6U);
  EXPECT_EQ(sut.controller_state(), tau::can::ControllerState::kErrorActive);
}

TEST(MemChannel, AFullRingIsATxDropLikeAFullSocketQueue) {
  auto bus = std::make_shared<MemBus>("t", 4);
  MemChannel sut(bus);
  for (std::uint8_t i = 0; i < 4; ++i) ASSERT_EQ(sut.send(frame(0x80, i)), TxStatus::kSent);
  EXPECT_EQ(sut.send(frame(0x80, 4)), TxStatus::kDropped);
  EXPECT_EQ(sut.send(frame(0x80, 5)), TxStatus::kDropped);
  EXPECT_EQ(sut.stats().tx_dropped, 2U);
  EXPECT_EQ(sut.stats().tx_consecutive_drops, 2U);
  EXPECT_EQ(sut.stats().tx_frames, 4U);
  std::array<RxFrame, 8> in{};
  ASSERT_EQ(bus->drive_receive_batch(in), 4U);  // the first four, not the dropped ones
  EXPECT_EQ(in[3].frame.data[0], 3);
  EXPECT_EQ(sut.send(frame(0x80, 6)), TxStatus::kSent);
  EXPECT_EQ(sut.stats().tx_consecutive_drops, 0U);  // a successful send ends the run
}

TEST(MemChannel, DrivesFloodingTheMasterCountAsReceiveDrops) {
  auto bus = std::make_shared<MemBus>("t", 4);
  MemChannel sut(bus);
  std::array<can_frame, 6> replies{};
  EXPECT_EQ(bus->drive_send_batch(replies), 4U);
  RxFrame rx{};
  EXPECT_EQ(sut.receive(rx), RxStatus::kData);
  EXPECT_EQ(sut.stats().rx_kernel_drops, 2U);  // as SO_RXQ_OVFL reports a full socket
}

TEST(MemChannel, EachSideIsWokenByTheOthersFrames) {
  auto bus = std::make_shared<MemBus>("t", 16);
  MemChannel sut(bus);
  EXPECT_FALSE(readable(bus->drive_fd()));
  ASSERT_TRUE(bus->drive_prepare_wait());  // nothing queued: the drives' thread may sleep
  ASSERT_EQ(sut.send(frame(0x80, 0)), TxStatus::kSent);
  EXPECT_TRUE(readable(bus->drive_fd()));
  std::array<RxFrame, 4> in{};
  EXPECT_EQ(bus->drive_receive_batch(in), 1U);
  EXPECT_FALSE(readable(bus->drive_fd()));  // drained with the frames

  EXPECT_FALSE(sut.wait_readable(0));
  std::thread drives([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const std::array<can_frame, 1> reply{frame(0x701, 0)};
    bus->drive_send_batch(reply);
  });
  EXPECT_TRUE(sut.wait_readable(10'000));  // returns on the frame, not on the time-out
  drives.join();
  RxFrame rx{};
  EXPECT_EQ(sut.receive(rx), RxStatus::kData);
  EXPECT_EQ(rx.frame.can_id, 0x701U);
}

// The master writes the eventfd once a sleep of the drives' thread, not once a frame: the
// other frames of the cycle find it awake (or about to take them).
TEST(MemChannel, OnlyTheFirstFrameAfterAPrepareWakesTheDrives) {
  auto bus = std::make_shared<MemBus>("t", 16);
  MemChannel sut(bus);
  ASSERT_EQ(sut.send(frame(0x80, 0)), TxStatus::kSent);
  EXPECT_FALSE(readable(bus->drive_fd())) << "woken although it never said it sleeps";
  EXPECT_FALSE(bus->drive_prepare_wait()) << "a frame is queued: take it, do not sleep";
  std::array<RxFrame, 8> in{};
  EXPECT_EQ(bus->drive_receive_batch(in), 1U);
  ASSERT_TRUE(bus->drive_prepare_wait());
  for (std::uint32_t id = 0x201; id <= 0x204; ++id) {
    ASSERT_EQ(sut.send(frame(id, 0)), TxStatus::kSent);
  }
  std::uint64_t writes = 0;
  ASSERT_EQ(::read(bus->drive_fd(), &writes, sizeof writes), static_cast<ssize_t>(sizeof writes));
  EXPECT_EQ(writes, 1U) << "one eventfd write for the four frames";
  EXPECT_EQ(bus->drive_receive_batch(in), 4U);
}

TEST(MemChannel, SendAndReceiveAllocateNothing) {
  auto bus = std::make_shared<MemBus>("t", 64);
  MemChannel sut(bus);
  const std::array<can_frame, 3> replies{frame(0x181, 0), frame(0x182, 0), frame(0x183, 0)};
  std::array<RxFrame, 8> in{};
  RxFrame rx{};
  std::size_t received = 0;
  tau::test::AllocationCounter counter;
  for (int cycle = 0; cycle < 1000; ++cycle) {
    (void)sut.send(frame(0x80, 0));
    (void)sut.send(frame(0x201, 0));
    (void)bus->drive_receive_batch(in);
    (void)bus->drive_send_batch(replies);
    while (sut.receive(rx) == RxStatus::kData) ++received;
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_EQ(received, 3000U);
  EXPECT_EQ(sut.stats().tx_dropped, 0U);
}

// One producer thread, one consumer thread per direction, many frames: every one arrives, in
// order (the tsan preset runs this: `threads`).
TEST(MemChannel, TwoThreadsMoveEveryFrameInOrder) {
  auto bus = std::make_shared<MemBus>("t", 32);
  MemChannel sut(bus);
  constexpr std::uint32_t kFrames = 20'000;
  std::uint32_t drive_mismatches = 0;  // both read after join()
  std::uint32_t drive_retries = 0;     // the master's ring was full: counted as an RX drop
  std::uint32_t lost_wakeups = 0;
  std::thread drives([&] {
    std::array<RxFrame, 16> in{};
    std::uint32_t expected = 0;
    while (expected < kFrames) {
      if (bus->drive_prepare_wait()) {  // as the fake drive runner sleeps
        // The master sends until every frame came back: a sleep that times out lost a wake-up.
        pollfd p{bus->drive_fd(), POLLIN, 0};
        if (::poll(&p, 1, 10'000) == 0) ++lost_wakeups;
      }
      const std::size_t n = bus->drive_receive_batch(in);
      for (std::size_t i = 0; i < n; ++i) {
        std::uint32_t v = 0;
        std::memcpy(&v, in[i].frame.data, sizeof v);
        if (v != expected) ++drive_mismatches;
        expected = v + 1;
        can_frame echo = in[i].frame;
        while (bus->drive_send_batch(std::span<const can_frame>(&echo, 1)) == 0) {
          ++drive_retries;
          std::this_thread::yield();
        }
      }
    }
  });
  std::uint32_t sent = 0;
  std::uint32_t echoed = 0;
  std::uint32_t mismatches = 0;
  RxFrame rx{};
  while (echoed < kFrames) {
    if (sent < kFrames) {
      can_frame f{};
      f.can_id = 0x201;
      f.len = 4;
      std::memcpy(f.data, &sent, sizeof sent);
      if (sut.send(f) == TxStatus::kSent) ++sent;
    }
    while (sut.receive(rx) == RxStatus::kData) {
      std::uint32_t v = 0;
      std::memcpy(&v, rx.frame.data, sizeof v);
      if (v != echoed) ++mismatches;
      echoed = v + 1;
    }
  }
  drives.join();
  EXPECT_EQ(drive_mismatches, 0U);
  EXPECT_EQ(mismatches, 0U);
  EXPECT_EQ(lost_wakeups, 0U);
  (void)sut.receive(rx);  // takes the last drop count
  EXPECT_EQ(sut.stats().rx_kernel_drops, drive_retries);
}

}  // namespace
