// Unit tests of the pure CiA 402 step (cia402_step.hpp): the enable walk with the target
// seeded to the actual position, quick stop, disable, the fault-reset rising edge and the
// per-cycle step limit. No bus, no clock: power states in, controlwords and targets out.
#include "tau/canopen/cia402_step.hpp"

#include <gtest/gtest.h>

#include <cstdint>

namespace {

using namespace tau::canopen;
using P = tau::cia402::PowerState;
namespace c402 = tau::cia402;

Cia402Input input(P state, Request request, std::int32_t actual, std::int32_t previous, std::int32_t caller,
                  std::int32_t max_step = 0) {
  return Cia402Input{state, request, actual, previous, caller, max_step};
}

TEST(Cia402Step, EnableWalksShutdownSwitchOnEnableOperationWithTheTargetSeededToActual) {
  Cia402Memory m;
  // Caller asks for 9999 all along; the drive must not see it before it is enabled.
  Cia402Output out = cia402_step(input(P::kSwitchOnDisabled, Request::kEnable, 500, 0, 9999), m);
  EXPECT_EQ(out.controlword, c402::kCmdShutdown);
  EXPECT_EQ(out.target_counts, 500);
  out = cia402_step(input(P::kReadyToSwitchOn, Request::kEnable, 500, out.target_counts, 9999), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdSwitchOn);
  EXPECT_EQ(out.target_counts, 500);
  out = cia402_step(input(P::kSwitchedOn, Request::kEnable, 501, out.target_counts, 9999), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdEnableOperation);
  EXPECT_EQ(out.target_counts, 501);
  EXPECT_FALSE(out.memory.was_enabled);
  // First cycle seen enabled: the drive still holds the seed, keep sending it.
  out = cia402_step(input(P::kOperationEnabled, Request::kEnable, 502, out.target_counts, 9999), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdEnableOperation);
  EXPECT_EQ(out.target_counts, 501);
  EXPECT_TRUE(out.memory.was_enabled);
  // From then on the caller's target goes through.
  out = cia402_step(input(P::kOperationEnabled, Request::kEnable, 501, out.target_counts, 9999), out.memory);
  EXPECT_EQ(out.target_counts, 9999);
  EXPECT_FALSE(out.target_limited);
}

TEST(Cia402Step, QuickStopAndDisable) {
  Cia402Memory m;
  m.was_enabled = true;
  Cia402Output out = cia402_step(input(P::kOperationEnabled, Request::kQuickStop, 700, 700, 800), m);
  EXPECT_EQ(out.controlword, c402::kCmdQuickStop);
  EXPECT_EQ(out.target_counts, 700) << "no setpoint but the actual position while stopping";
  out = cia402_step(input(P::kQuickStopActive, Request::kQuickStop, 700, 700, 800), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdQuickStop);
  out = cia402_step(input(P::kFault, Request::kQuickStop, 700, 700, 800), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdDisableVoltage) << "a drive in Fault gets Disable voltage";
  // Enable from Quick stop active: through Switch on disabled first.
  out = cia402_step(input(P::kQuickStopActive, Request::kEnable, 700, 700, 800), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdDisableVoltage);
  out = cia402_step(input(P::kOperationEnabled, Request::kDisable, 700, 700, 800), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdDisableOperation);
  out = cia402_step(input(P::kSwitchedOn, Request::kDisable, 700, 700, 800), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdShutdown);
}

TEST(Cia402Step, FaultResetIsARisingEdgeOfBit7HeldUntilTheDriveLeavesFault) {
  Cia402Memory m;
  m.reset_phase = ResetPhase::kLow;  // what Master::fault_reset() arms
  Cia402Output out = cia402_step(input(P::kFault, Request::kEnable, 0, 0, 0), m);
  EXPECT_EQ(out.controlword & 0x80, 0) << "bit 7 low first";
  EXPECT_EQ(out.memory.reset_phase, ResetPhase::kHigh);
  out = cia402_step(input(P::kFault, Request::kEnable, 0, 0, 0), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdFaultReset) << "then the rising edge";
  EXPECT_TRUE(c402::fault_reset_edge(0x0000, out.controlword));
  out = cia402_step(input(P::kFault, Request::kEnable, 0, 0, 0), out.memory);
  EXPECT_EQ(out.controlword, c402::kCmdFaultReset) << "held high while in Fault";
  // The drive left Fault: the request takes over again, bit 7 drops.
  out = cia402_step(input(P::kSwitchOnDisabled, Request::kEnable, 0, 0, 0), out.memory);
  EXPECT_EQ(out.memory.reset_phase, ResetPhase::kNone);
  EXPECT_EQ(out.controlword, c402::kCmdShutdown);
}

TEST(Cia402Step, FaultResetGivesUpAfterTheResetCycles) {
  Cia402Memory m;
  m.reset_phase = ResetPhase::kLow;
  Cia402Output out = cia402_step(input(P::kFault, Request::kDisable, 0, 0, 0), m);
  std::uint32_t high = 0;
  for (std::uint32_t i = 0; i < kResetCycles + 5 && out.memory.reset_phase != ResetPhase::kNone; ++i) {
    out = cia402_step(input(P::kFault, Request::kDisable, 0, 0, 0), out.memory);
    if (out.controlword == c402::kCmdFaultReset) ++high;
  }
  EXPECT_EQ(out.memory.reset_phase, ResetPhase::kNone);
  EXPECT_EQ(high, kResetCycles - 1);
  EXPECT_EQ(out.controlword, c402::kCmdDisableVoltage);
}

TEST(Cia402Step, StepLimitClampsTheCallersTargetBothWays) {
  Cia402Memory m;
  m.was_enabled = true;
  Cia402Output out = cia402_step(input(P::kOperationEnabled, Request::kEnable, 1000, 1000, 3000, 500), m);
  EXPECT_EQ(out.target_counts, 1500);
  EXPECT_TRUE(out.target_limited);
  out = cia402_step(input(P::kOperationEnabled, Request::kEnable, 1500, 1500, -3000, 500), out.memory);
  EXPECT_EQ(out.target_counts, 1000);
  EXPECT_TRUE(out.target_limited);
  out = cia402_step(input(P::kOperationEnabled, Request::kEnable, 1000, 1000, 1400, 500), out.memory);
  EXPECT_EQ(out.target_counts, 1400);
  EXPECT_FALSE(out.target_limited);
  out = cia402_step(input(P::kOperationEnabled, Request::kEnable, 1400, 1400, 2'000'000'000, 0), out.memory);
  EXPECT_EQ(out.target_counts, 2'000'000'000) << "0 = no limit";
  // Near the int32 ends the limited target neither overflows nor wraps.
  out = cia402_step(input(P::kOperationEnabled, Request::kEnable, 0, INT32_MAX - 10, INT32_MIN, 100), out.memory);
  EXPECT_EQ(out.target_counts, INT32_MAX - 110);
}

TEST(Cia402Step, DisableVoltageRemovesPowerAtOnceInEveryState) {
  for (const P p : {P::kOperationEnabled, P::kSwitchedOn, P::kReadyToSwitchOn, P::kQuickStopActive,
                    P::kSwitchOnDisabled, P::kFault}) {
    const Cia402Output out =
        cia402_step(input(p, Request::kDisableVoltage, 700, 650, 9999), Cia402Memory{});
    EXPECT_EQ(out.controlword, c402::kCmdDisableVoltage) << static_cast<int>(p);
    EXPECT_EQ(out.target_counts, 700) << "holds the actual position";
  }
}

}  // namespace
