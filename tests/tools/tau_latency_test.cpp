// tau-latency's arithmetic (tools/tau-latency/latency.hpp): which RPDO1 answers which command,
// the outcomes that are not a measurement, and the nearest-rank percentiles.
#include <gtest/gtest.h>

#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "tau-latency/latency.hpp"

namespace {

using tau::latency::CommandResult;
using tau::latency::match_commands;
using tau::latency::Outcome;
using tau::latency::summarize;
using tau::latency::TargetSample;
using tau::latency::WrittenCommand;

// One drive receiving an RPDO1 every 1000 ns from t = 0 with the given targets.
std::vector<TargetSample> drive(const std::vector<std::int32_t>& targets) {
  std::vector<TargetSample> out;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    out.push_back({static_cast<std::int64_t>(i) * 1000, targets[i]});
  }
  return out;
}

TEST(TauLatencyMatch, FirstChangedTargetAfterTheWriteIsTheMotion) {
  const std::vector<std::vector<TargetSample>> drives{drive({5, 5, 5, 5, 7, 9, 9, 9})};
  const std::vector<WrittenCommand> commands{{2500, true}};

  const std::vector<CommandResult> sut = match_commands(commands, drives);

  ASSERT_EQ(sut.size(), 1U);
  EXPECT_EQ(sut[0].outcome, Outcome::kMoved);
  EXPECT_EQ(sut[0].latency_ns, 4000 - 2500);
}

TEST(TauLatencyMatch, EarliestDriveCounts) {
  const std::vector<std::vector<TargetSample>> drives{drive({1, 1, 1, 1, 1, 2}),
                                                      drive({3, 3, 3, 4, 4, 4})};
  const std::vector<WrittenCommand> commands{{1500, true}};

  const std::vector<CommandResult> sut = match_commands(commands, drives);

  EXPECT_EQ(sut[0].outcome, Outcome::kMoved);
  EXPECT_EQ(sut[0].latency_ns, 3000 - 1500);
}

TEST(TauLatencyMatch, ChangeAfterTheNextCommandIsNoMotion) {
  const std::vector<std::vector<TargetSample>> drives{drive({1, 1, 1, 1, 1, 1, 2, 2})};
  const std::vector<WrittenCommand> commands{{2500, true}, {4500, true}};

  const std::vector<CommandResult> sut = match_commands(commands, drives);

  EXPECT_EQ(sut[0].outcome, Outcome::kNoMotion);
  EXPECT_EQ(sut[1].outcome, Outcome::kMoved);
  EXPECT_EQ(sut[1].latency_ns, 6000 - 4500);
}

TEST(TauLatencyMatch, StillMovingOrNoHistoryIsNotAtRest) {
  const std::vector<std::vector<TargetSample>> drives{drive({1, 2, 3, 4, 5, 6})};
  const std::vector<WrittenCommand> commands{{500, true}, {3500, true}};

  const std::vector<CommandResult> sut = match_commands(commands, drives);

  EXPECT_EQ(sut[0].outcome, Outcome::kNotAtRest);  // one RPDO1 before it
  EXPECT_EQ(sut[1].outcome, Outcome::kNotAtRest);  // the target was changing
}

TEST(TauLatencyMatch, RejectedIsNotMatched) {
  const std::vector<std::vector<TargetSample>> drives{drive({1, 1, 1, 2})};
  const std::vector<WrittenCommand> commands{{2500, false}};

  const std::vector<CommandResult> sut = match_commands(commands, drives);

  EXPECT_EQ(sut[0].outcome, Outcome::kRejected);
  EXPECT_EQ(tau::latency::count_of(sut, Outcome::kRejected), 1U);
  EXPECT_TRUE(tau::latency::moved_latencies(sut).empty());
}

TEST(TauLatencySummary, NearestRankPercentiles) {
  std::vector<std::int64_t> values;
  for (std::int64_t v = 100; v >= 1; --v) values.push_back(v);  // 1..100, unsorted

  const tau::latency::Summary sut = summarize(values);

  EXPECT_EQ(sut.count, 100U);
  EXPECT_EQ(sut.p50_ns, 50);
  EXPECT_EQ(sut.p99_ns, 99);
  EXPECT_EQ(sut.max_ns, 100);
  EXPECT_EQ(summarize({7}).p99_ns, 7);
  EXPECT_EQ(summarize({}).count, 0U);
}

TEST(TauLatencyTargetLog, OneVectorPerNodeInFileOrder) {
  std::istringstream in(
      "node,sync_count,sync_counter,rx_time_ns,controlword,target_counts,superseded,"
      "actual_counts\n"
      "1,1,-1,1000,0x000F,5,0,5\n"
      "2,1,-1,1010,0x000F,-7,0,-7\n"
      "1,2,-1,2000,0x000F,6,0,5\n"
      "2,2,-1,20");  // being written

  const auto sut = tau::latency::parse_target_log(in);

  ASSERT_EQ(sut.size(), 2U);
  ASSERT_EQ(sut[0].size(), 2U);
  EXPECT_EQ(sut[0][1].rx_time_ns, 2000);
  EXPECT_EQ(sut[0][1].target_counts, 6);
  ASSERT_EQ(sut[1].size(), 1U);
  EXPECT_EQ(sut[1][0].target_counts, -7);
}

TEST(TauLatencyTargetLog, MalformedRowNamesItsLine) {
  std::istringstream in("header\n1,1,-1,1000,0x000F,5,0,5\nnot,a,row\n");

  EXPECT_THROW((void)tau::latency::parse_target_log(in), std::runtime_error);
}

}  // namespace
