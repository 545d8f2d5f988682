// Unit tests of supervision alone (supervision.hpp): latching, the master's stop on a new
// cause, NMT start arming, heartbeat (timeout, NMT state with its grace after the start), EMCY,
// the statusword checks (fault, following error, not following), TPDO1 silence per SYNC, and
// the fault reset rules (what is kept, what goes away while it runs, when it settles). Pure
// functions over a DriveState and a Watch: no master, no bus, time as numbers.
#include "tau/canopen/supervision.hpp"

#include <gtest/gtest.h>

namespace {

using namespace tau::canopen;
using P = tau::cia402::PowerState;
namespace c402 = tau::cia402;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kStart = 10'000 * kMs;  // NMT start
constexpr std::uint32_t kSilentAfter = 3;      // tpdo_timeout_cycles
constexpr std::uint32_t kNotFollowingAfter = 4;

DriveConfig config() {
  DriveConfig c;
  c.heartbeat_timeout_ms = 150;
  return c;
}

class SupervisionTest : public ::testing::Test {
 protected:
  /// Armed at kStart, a TPDO1 in: an enabled drive following its target.
  void SetUp() override {
    arm(sut_, watch_, kStart);
    sut_.position_valid = true;
    sut_.power = P::kOperationEnabled;
    sut_.statusword = c402::kSwFollowingTarget;
  }

  std::uint32_t check(std::int64_t now) {
    return check_drive(sut_, watch_, config_, kNotFollowingAfter, now);
  }
  /// One SYNC period: the TPDO1 answered it or not, then the check before the next SYNC.
  std::uint32_t sync(bool answered) {
    if (answered) watch_.tpdo1_since_sync = true;
    return check_tpdo1(sut_, watch_, kSilentAfter);
  }

  DriveState sut_{};
  Watch watch_{};
  DriveConfig config_ = config();
};

// ---- latching and the master's reaction ---------------------------------------------------------
TEST(Latch, ACauseIsNewOnlyTheFirstTimeAndIsActiveEachTime) {
  DriveState sut{};
  EXPECT_TRUE(latch_causes(sut, kFaultEmcy));
  EXPECT_FALSE(latch_causes(sut, kFaultEmcy)) << "already latched";
  sut.active_faults = 0;
  EXPECT_FALSE(latch_causes(sut, kFaultEmcy));
  EXPECT_EQ(sut.active_faults, kFaultEmcy) << "present again";
  EXPECT_TRUE(latch_causes(sut, kFaultEmcy | kFaultHeartbeat)) << "one of them is new";
  EXPECT_EQ(sut.faults, kFaultEmcy | kFaultHeartbeat);
}

TEST(Latch, OnlyADriveAskedToEnableIsQuickStopped) {
  DriveState sut{};
  sut.request = Request::kEnable;
  EXPECT_TRUE(stop_on_fault(sut));
  EXPECT_EQ(sut.request, Request::kQuickStop);
  EXPECT_FALSE(stop_on_fault(sut));
  sut.request = Request::kDisable;
  EXPECT_FALSE(stop_on_fault(sut));
  EXPECT_EQ(sut.request, Request::kDisable);
}

TEST(Arm, StartsAfreshKeepingTheCausesOfTheDriveItself) {
  DriveState sut{};
  Watch watch{};
  sut.active_faults = kFaultRemoteReset | kFaultNmtState | kFaultConfig | kFaultSilent |
                      kFaultHeartbeat | kFaultDrive | kFaultEmcy;
  sut.faults = sut.active_faults;
  sut.tpdo1_missed_cycles = 7;
  watch.operational_seen = true;

  arm(sut, watch, kStart);

  EXPECT_TRUE(watch.expect_operational);
  EXPECT_FALSE(watch.operational_seen);
  EXPECT_TRUE(watch.tpdo1_since_sync) << "nothing can have answered a SYNC yet";
  EXPECT_EQ(watch.last_heartbeat_ns, kStart);
  EXPECT_EQ(sut.tpdo1_missed_cycles, 0U);
  EXPECT_EQ(sut.active_faults, kFaultDrive | kFaultEmcy)
      << "communication causes come back if they persist";
  EXPECT_NE(sut.faults & kFaultSilent, 0U) << "latched ones stay latched";
}

// ---- heartbeat ----------------------------------------------------------------------------------
TEST_F(SupervisionTest, AHeartbeatLateByMoreThanItsTimeoutIsAFault) {
  EXPECT_EQ(check(kStart + 150 * kMs), 0U) << "exactly the timeout is still in time";
  EXPECT_EQ(check(kStart + 150 * kMs + 1), kFaultHeartbeat);
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kOperational, kStart + 200 * kMs), 0U);
  EXPECT_EQ(check(kStart + 300 * kMs), 0U) << "the time runs from the last heartbeat";
}

TEST_F(SupervisionTest, AHeartbeatClearsTheActiveHeartbeatCauseButNotTheLatch) {
  ASSERT_TRUE(latch_causes(sut_, check(kStart + 151 * kMs)));
  (void)on_heartbeat(sut_, watch_, config_, NmtState::kOperational, kStart + 152 * kMs);
  EXPECT_TRUE(sut_.heartbeat_seen);
  EXPECT_EQ(sut_.nmt, NmtState::kOperational);
  EXPECT_EQ(sut_.active_faults & kFaultHeartbeat, 0U);
  EXPECT_NE(sut_.faults & kFaultHeartbeat, 0U) << "until a fault reset finds it gone";
}

TEST_F(SupervisionTest, APreOperationalHeartbeatRightAfterTheStartIsNoFault) {
  // Sent before the drive processed our NMT start: within the heartbeat timeout of it.
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kPreOperational, kStart + 150 * kMs), 0U);
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kPreOperational, kStart + 150 * kMs + 1),
            kFaultNmtState)
      << "long after the start";
}

TEST_F(SupervisionTest, LeavingOperationalOnceSeenIsAFaultAtOnce) {
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kOperational, kStart + 1 * kMs), 0U);
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kPreOperational, kStart + 2 * kMs),
            kFaultNmtState);
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kStopped, kStart + 3 * kMs),
            kFaultNmtState);
  sut_.active_faults |= kFaultNmtState;
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kOperational, kStart + 4 * kMs), 0U);
  EXPECT_EQ(sut_.active_faults & kFaultNmtState, 0U) << "back in Operational: the cause is gone";
}

TEST_F(SupervisionTest, NothingIsWatchedBeforeTheNmtStart) {
  watch_.expect_operational = false;
  EXPECT_EQ(on_heartbeat(sut_, watch_, config_, NmtState::kPreOperational, kStart + 10'000 * kMs),
            0U);
  sut_.power = P::kFault;
  EXPECT_EQ(check(kStart + 10'000 * kMs), 0U);
}

// ---- EMCY ---------------------------------------------------------------------------------------
TEST(Emcy, AnErrorIsACauseAndNoErrorTakesItAway) {
  DriveState sut{};
  EXPECT_EQ(on_emcy(sut, Emcy{2, 0x8130, 0x11, {}}), kFaultEmcy);
  EXPECT_EQ(sut.emcy_count, 1U);
  EXPECT_EQ(sut.last_emcy_code, 0x8130);
  EXPECT_EQ(sut.last_emcy_register, 0x11);
  sut.active_faults = kFaultEmcy;

  EXPECT_EQ(on_emcy(sut, Emcy{2, kEmcyNoError, 0, {}}), 0U);

  EXPECT_EQ(sut.emcy_count, 2U);
  EXPECT_EQ(sut.active_faults & kFaultEmcy, 0U);
  EXPECT_EQ(sut.last_emcy_code, kEmcyNoError);
}

// ---- the statusword -----------------------------------------------------------------------------
TEST_F(SupervisionTest, AFaultOrFaultReactionIsTheDrivesFault) {
  sut_.power = P::kFaultReactionActive;
  EXPECT_EQ(check(kStart), kFaultDrive);
  sut_.power = P::kFault;
  EXPECT_EQ(check(kStart), kFaultDrive);
  sut_.active_faults |= kFaultDrive;
  sut_.power = P::kSwitchOnDisabled;
  EXPECT_EQ(check(kStart), 0U);
  EXPECT_EQ(sut_.active_faults & kFaultDrive, 0U);
}

TEST_F(SupervisionTest, NoStatuswordCheckBeforeTheFirstTpdo) {
  sut_.position_valid = false;
  sut_.power = P::kFault;
  EXPECT_EQ(check(kStart), 0U);
  EXPECT_EQ(check(kStart + 151 * kMs), kFaultHeartbeat) << "the heartbeat is watched anyway";
}

TEST_F(SupervisionTest, AFollowingErrorCountsOnlyWhileEnabled) {
  sut_.statusword |= c402::kSwFollowingError;
  EXPECT_EQ(check(kStart), kFaultFollowingError);
  sut_.active_faults |= kFaultFollowingError;
  sut_.power = P::kSwitchedOn;
  EXPECT_EQ(check(kStart), 0U);
  EXPECT_EQ(sut_.active_faults & kFaultFollowingError, 0U);
}

TEST_F(SupervisionTest, AnIgnoredTargetIsAFaultAfterItsCycles) {
  sut_.statusword = 0;  // enabled, bit 12 = 0
  for (std::uint32_t i = 1; i < kNotFollowingAfter; ++i)
    EXPECT_EQ(check(kStart), 0U) << "cycle " << i;
  EXPECT_EQ(check(kStart), kFaultNotFollowing);
  EXPECT_EQ(check(kStart), kFaultNotFollowing) << "and stays";
  sut_.active_faults |= kFaultNotFollowing;

  sut_.statusword = c402::kSwFollowingTarget;
  EXPECT_EQ(check(kStart), 0U);

  EXPECT_EQ(watch_.not_following, 0U) << "counted afresh";
  EXPECT_EQ(sut_.active_faults & kFaultNotFollowing, 0U);
  sut_.statusword = 0;
  EXPECT_EQ(check(kStart), 0U);
}

// ---- TPDO1 silence ------------------------------------------------------------------------------
TEST_F(SupervisionTest, ADriveIsSilentAfterTpdoTimeoutCyclesSyncsWithoutATpdo1) {
  EXPECT_EQ(check_tpdo1(sut_, watch_, kSilentAfter), 0U) << "armed: the first SYNC is answered";
  EXPECT_EQ(sync(false), 0U);
  EXPECT_EQ(sync(false), 0U);
  EXPECT_EQ(sync(false), kFaultSilent);
  EXPECT_EQ(sut_.tpdo1_missed_cycles, 3U);
  EXPECT_EQ(sync(false), kFaultSilent) << "still silent";
}

TEST_F(SupervisionTest, OneTpdo1StartsTheCountAgainAndEndsTheSilence) {
  (void)sync(false);
  (void)sync(false);
  EXPECT_EQ(sync(true), 0U);
  EXPECT_EQ(sut_.tpdo1_missed_cycles, 0U);
  EXPECT_EQ(sync(false), 0U) << "two more missing SYNCs are not three";
  EXPECT_EQ(sync(false), 0U);
  ASSERT_EQ(sync(false), kFaultSilent);
  sut_.active_faults |= kFaultSilent;
  EXPECT_EQ(sync(true), 0U);
  EXPECT_EQ(sut_.active_faults & kFaultSilent, 0U);
}

// ---- fault reset --------------------------------------------------------------------------------
TEST_F(SupervisionTest, AResetKeepsOnlyTheCausesStillPresent) {
  sut_.faults = kFaultEmcy | kFaultFollowingError | kFaultDrive;
  sut_.active_faults = kFaultDrive;

  begin_reset(sut_, watch_);

  EXPECT_EQ(sut_.faults, kFaultDrive);
  EXPECT_TRUE(watch_.clearing);
  EXPECT_EQ(watch_.syncs_checked, 0U);
}

TEST_F(SupervisionTest, ACauseThatGoesAwayWhileTheResetRunsIsUnlatched) {
  sut_.faults = sut_.active_faults = kFaultDrive | kFaultSilent;
  begin_reset(sut_, watch_);
  sut_.active_faults &= ~kFaultDrive;  // the drive left Fault

  settle_reset(sut_, watch_, false);

  EXPECT_EQ(sut_.faults, kFaultSilent);
  EXPECT_TRUE(watch_.clearing) << "not settled yet";
  settle_reset(sut_, watch_, true);
  EXPECT_FALSE(watch_.clearing);
  sut_.active_faults = 0;
  settle_reset(sut_, watch_, true);
  EXPECT_EQ(sut_.faults, kFaultSilent) << "after the reset nothing is unlatched by itself";
}

TEST_F(SupervisionTest, AResetSettlesAfterTwoSyncsOrAsManyAsMadeTheDriveSilent) {
  begin_reset(sut_, watch_);
  EXPECT_FALSE(reset_saw_enough_syncs(sut_, watch_, kSilentAfter));
  count_reset_sync(watch_);
  EXPECT_FALSE(reset_saw_enough_syncs(sut_, watch_, kSilentAfter));
  count_reset_sync(watch_);
  EXPECT_TRUE(reset_saw_enough_syncs(sut_, watch_, kSilentAfter)) << "not silent: two SYNCs";

  sut_.faults |= kFaultSilent;
  EXPECT_FALSE(reset_saw_enough_syncs(sut_, watch_, kSilentAfter)) << "silent: three";
  count_reset_sync(watch_);
  EXPECT_TRUE(reset_saw_enough_syncs(sut_, watch_, kSilentAfter));
}

TEST_F(SupervisionTest, SyncsAreCountedOnlyWhileAResetRunsAndTheCountSaturates) {
  count_reset_sync(watch_);
  EXPECT_EQ(watch_.syncs_checked, 0U);
  begin_reset(sut_, watch_);
  watch_.syncs_checked = 0xFFFE;
  count_reset_sync(watch_);
  count_reset_sync(watch_);
  EXPECT_EQ(watch_.syncs_checked, 0xFFFFU);
}

// A silent drive whose cause is removed just before the reset: it answers again during the
// reset, within as many SYNCs as made it silent, and the reset unlatches the silence.
TEST_F(SupervisionTest, ASilentDriveThatAnswersDuringTheResetIsUnlatched) {
  for (int i = 0; i < 4; ++i) (void)latch_causes(sut_, sync(false));
  ASSERT_NE(sut_.faults & kFaultSilent, 0U);
  begin_reset(sut_, watch_);
  bool settled = false;
  for (int i = 0; i < 10 && !settled; ++i) {
    (void)latch_causes(sut_, sync(i >= 1));  // late: the first SYNC of the reset is unanswered
    count_reset_sync(watch_);
    settled = reset_saw_enough_syncs(sut_, watch_, kSilentAfter);
    settle_reset(sut_, watch_, settled);
  }
  EXPECT_TRUE(settled);
  EXPECT_EQ(sut_.faults, 0U);
  EXPECT_FALSE(watch_.clearing);
}

}  // namespace
