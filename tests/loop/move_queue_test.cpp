#include "tau/loop/move_queue.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace {

using tau::loop::Move;
using tau::loop::MoveQueue;

Move move(std::uint32_t client, std::uint64_t seq) {
  Move m;
  m.client_id = client;
  m.seq = seq;
  return m;
}

std::vector<std::uint64_t> drain_seqs(MoveQueue& q) {
  std::vector<std::uint64_t> seqs;
  q.drain([&](const Move& m) { seqs.push_back(m.seq); });
  return seqs;
}

TEST(MoveQueue, KeepsOrderAndRefusesWhenFull) {
  MoveQueue q;
  EXPECT_TRUE(q.empty());
  for (std::uint64_t s = 1; s <= MoveQueue::kCapacity; ++s) EXPECT_TRUE(q.push(move(1, s)));
  EXPECT_TRUE(q.full());
  EXPECT_FALSE(q.push(move(1, 99)));
  EXPECT_EQ(q.size(), MoveQueue::kCapacity);
  EXPECT_EQ(q.back().seq, MoveQueue::kCapacity);
  Move out;
  ASSERT_TRUE(q.pop(out));
  EXPECT_EQ(out.seq, 1U);
  EXPECT_TRUE(q.push(move(1, 17)));  // wraps around the ring
  EXPECT_EQ(q.back().seq, 17U);
  const auto seqs = drain_seqs(q);
  ASSERT_EQ(seqs.size(), MoveQueue::kCapacity);
  for (std::size_t i = 0; i < seqs.size(); ++i) EXPECT_EQ(seqs[i], i + 2);
  EXPECT_TRUE(q.empty());
  EXPECT_FALSE(q.pop(out));
}

TEST(MoveQueue, RemovesOneMoveOfItsClientKeepingTheOthersInOrder) {
  MoveQueue q;
  Move out;
  for (std::uint64_t s = 1; s <= 3; ++s) (void)q.push(move(1, s));
  (void)q.pop(out);  // head not at slot 0
  for (std::uint64_t s = 4; s <= 6; ++s) (void)q.push(move(1, s));
  EXPECT_FALSE(q.remove(2, 4));  // another client's seq
  EXPECT_FALSE(q.remove(1, 1));  // already taken
  EXPECT_TRUE(q.remove(1, 4));
  EXPECT_FALSE(q.remove(1, 4));
  EXPECT_EQ(drain_seqs(q), (std::vector<std::uint64_t>{2, 3, 5, 6}));
}

}  // namespace
