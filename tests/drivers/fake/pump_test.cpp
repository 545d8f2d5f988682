// tau::fake::pump(): the socket-free step of DriveRunner. The replies of every node to one SYNC
// must leave together, in arrival order of the SYNCs, also when the runner was late and finds
// many SYNCs queued at once (a starved fake drive used to send node 1's backlog, write its
// target log, then node 2's, ..., so the master saw one node fresh and the others stale).
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "support/alloc_counter.hpp"
#include "tau/canopen/frames.hpp"
#include "tau/fake/drive.hpp"
#include "tau/fake/runner.hpp"

namespace {

namespace co = tau::canopen;
using tau::can::RxFrame;
using tau::fake::Drive;
using tau::fake::DriveSpec;
using tau::fake::pump;

constexpr std::int64_t kMs = 1'000'000;

RxFrame rx_of(const can_frame& f) {
  RxFrame r{};
  r.frame = f;
  return r;
}
RxFrame sync_frame() {
  can_frame f{};
  co::encode(co::Sync{}, f);
  return rx_of(f);
}

class FakePump : public ::testing::Test {
 protected:
  void SetUp() override {
    for (std::uint8_t n = 1; n <= 3; ++n) {
      DriveSpec c;
      c.node_id = n;
      drives_.emplace_back(c);
    }
    for (Drive& d : drives_) d.power_on(now_);
    // Boot-up messages, then NMT start for all nodes: Operational, TPDO1 on every SYNC.
    can_frame start{};
    co::encode(co::Nmt{co::NmtCommand::kStart, 0}, start);
    const std::array<RxFrame, 1> frames{rx_of(start)};
    const std::size_t n = pump(drives_, frames, now_, out_);
    ASSERT_EQ(n, 3U) << "three boot-up messages";
    for (const Drive& d : drives_) ASSERT_EQ(d.nmt_state(), tau::fake::NmtState::kOperational);
    // A first SYNC (TPDO1 + TPDO2 of every node), so TPDO2 is next due ten SYNCs later.
    now_ += 4 * kMs;
    const std::array<RxFrame, 1> first{sync_frame()};
    ASSERT_EQ(pump(drives_, first, now_, out_), 6U);
  }

  std::int64_t now_ = 1'000 * kMs;
  std::vector<Drive> drives_;
  std::array<can_frame, 256> out_{};
};

TEST_F(FakePump, RepliesToQueuedSyncsLeaveInSyncOrderForAllNodes) {
  std::vector<RxFrame> syncs(5, sync_frame());  // five SYNCs found queued at one wake-up
  now_ += 20 * kMs;
  const std::size_t n = pump(drives_, syncs, now_, out_);
  ASSERT_EQ(n, 15U) << "one TPDO1 per node and SYNC (TPDO2 only every 10th)";
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(out_[i].can_id, co::kCobTpdo1Base + 1 + i % 3)
        << "frame " << i << ": SYNC " << i / 3 + 1 << " must be answered by nodes 1, 2, 3 "
        << "before the next SYNC's replies";
  }
  for (const Drive& d : drives_) EXPECT_EQ(d.sync_count(), 6U);
}

TEST_F(FakePump, RepliesThatDoNotFitStayQueuedForTheNextCall) {
  std::vector<RxFrame> syncs(4, sync_frame());
  now_ += 16 * kMs;
  std::array<can_frame, 5> small{};
  ASSERT_EQ(pump(drives_, syncs, now_, small), 5U);
  std::vector<canid_t> ids;
  for (const can_frame& f : small) ids.push_back(f.can_id);
  const std::size_t rest = pump(drives_, {}, now_, out_);
  EXPECT_EQ(rest, 7U) << "12 replies in all, none lost";
  for (std::size_t i = 0; i < rest; ++i) ids.push_back(out_[i].can_id);
  std::array<int, 3> per_node{};
  for (canid_t id : ids) {
    ASSERT_GE(id, co::kCobTpdo1Base + 1);
    ASSERT_LE(id, co::kCobTpdo1Base + 3);
    ++per_node[id - co::kCobTpdo1Base - 1];
  }
  EXPECT_EQ(per_node, (std::array<int, 3>{4, 4, 4}));
}

// The in-memory bus stamps each frame when the master sent it; its drives' thread looks for
// frames every 250 us, and with frame_times a frame still arrives at its stamp (never later
// than now). Without, or unstamped, it arrives now, as from a socket.
TEST_F(FakePump, WithFrameTimesAStampedFrameArrivesAtItsStamp) {
  auto rpdo = [](std::int64_t stamp) {
    can_frame f{};
    co::encode(co::Rpdo1{1, 0x0006, 42}, f);
    RxFrame r = rx_of(f);
    r.timestamp_ns = stamp;
    return r;
  };
  now_ += 4 * kMs;
  const std::array<RxFrame, 4> frames{rpdo(now_ - 200'000), rpdo(now_ + 50'000), rpdo(0),
                                      rpdo(now_ - 100'000)};
  (void)pump(drives_, std::span<const RxFrame>(frames.data(), 3), now_, out_, true);
  (void)pump(drives_, std::span<const RxFrame>(frames.data() + 3, 1), now_, out_, false);
  const std::array<RxFrame, 1> sync{sync_frame()};  // latches the last (synchronous RPDO1)
  (void)pump(drives_, sync, now_, out_);
  std::vector<std::int64_t> at;
  tau::fake::TargetRecord r{};
  while (drives_[0].pop_target_record(r)) at.push_back(r.rx_time_ns);
  EXPECT_EQ(at, (std::vector<std::int64_t>{now_ - 200'000, now_, now_, now_}));
}

TEST_F(FakePump, DoesNotAllocate) {
  std::vector<RxFrame> syncs(8, sync_frame());
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 50; ++i) {
    now_ += 4 * kMs;
    (void)pump(drives_, syncs, now_, out_);
  }
  EXPECT_EQ(counter.count(), 0U);
}

}  // namespace
