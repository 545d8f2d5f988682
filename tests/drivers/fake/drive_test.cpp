// Unit tests of the fake drive's pure state machine (tau::fake::Drive): no sockets, explicit time.
#include "tau/fake/drive.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "support/alloc_counter.hpp"
#include "tau/canopen/frames.hpp"
#include "tau/canopen/objects.hpp"

namespace {

namespace co = tau::canopen;
namespace od = tau::canopen::od;
using tau::cia402::PowerState;
using tau::fake::Drive;
using tau::fake::DriveSpec;
using tau::fake::NmtState;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint8_t kNode = 3;

/// A drive on a simulated clock, with helpers that speak to it as a master would.
class FakeDriveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    sut_.power_on(now_);
    boot_frames_ = drain();
  }

  static DriveSpec config() {
    DriveSpec c;
    c.node_id = kNode;
    return c;
  }

  /// Delivers a frame at the current time, returns what the drive sends right away.
  std::vector<can_frame> feed(const can_frame& f) {
    sut_.on_frame(f, now_);
    return drain();
  }
  std::vector<can_frame> drain() {
    std::vector<can_frame> out;
    can_frame f{};
    while (sut_.pop_tx(now_, f)) out.push_back(f);
    return out;
  }
  /// Advances the clock in 1 ms ticks, collecting the frames sent meanwhile.
  std::vector<can_frame> advance(std::int64_t dt_ns) {
    std::vector<can_frame> out;
    const std::int64_t end = now_ + dt_ns;
    while (now_ < end) {
      now_ = std::min(end, now_ + kMs);
      sut_.on_tick(now_);
      for (const can_frame& f : drain()) out.push_back(f);
    }
    return out;
  }

  std::vector<can_frame> nmt(co::NmtCommand cmd, std::uint8_t node = kNode) {
    can_frame f{};
    co::encode(co::Nmt{cmd, node}, f);
    return feed(f);
  }
  std::vector<can_frame> sync() {
    can_frame f{};
    if (sync_overflow_ == 0) {
      co::encode(co::Sync{}, f);
    } else {
      sync_counter_ = sync_counter_ >= sync_overflow_ ? 1 : sync_counter_ + 1;
      co::encode(co::Sync{true, sync_counter_}, f);
    }
    return feed(f);
  }
  std::vector<can_frame> rpdo(std::uint16_t cw, std::int32_t target) {
    can_frame f{};
    co::encode(co::Rpdo1{kNode, cw, target}, f);
    return feed(f);
  }
  /// One SYNC cycle: RPDO, 1 ms later the SYNC; returns the frames answering the SYNC.
  std::vector<can_frame> cycle(std::uint16_t cw, std::int32_t target) {
    std::vector<can_frame> out = rpdo(cw, target);
    for (const can_frame& f : advance(kMs)) out.push_back(f);
    for (const can_frame& f : sync()) out.push_back(f);
    return out;
  }
  co::Sdo sdo(co::SdoKind kind, std::uint16_t index, std::uint8_t sub, std::uint8_t size = 0,
              std::uint32_t value = 0) {
    can_frame f{};
    co::encode(co::Sdo{kNode, kind, index, sub, size, value}, f);
    const std::vector<can_frame> out = with_id(feed(f), co::kCobSdoResponseBase + kNode);
    EXPECT_EQ(out.size(), 1U) << "one SDO response per request";
    co::Sdo resp{};
    if (out.empty()) return resp;
    EXPECT_TRUE(co::decode(out[0], resp));
    return resp;
  }
  co::Sdo read(std::uint16_t index, std::uint8_t sub) {
    return sdo(co::SdoKind::kUploadRequest, index, sub);
  }
  co::Sdo write(std::uint16_t index, std::uint8_t sub, std::uint8_t size, std::uint32_t value) {
    return sdo(co::SdoKind::kDownloadRequest, index, sub, size, value);
  }
  void write_ok(std::uint16_t index, std::uint8_t sub, std::uint8_t size, std::uint32_t value) {
    const co::Sdo r = write(index, sub, size, value);
    ASSERT_EQ(r.kind, co::SdoKind::kDownloadResponse)
        << std::hex << "write 0x" << index << " sub " << int(sub) << " aborted 0x" << r.value;
  }
  /// Pre-operational -> configured for CSP -> Operational -> Operation enabled at `position`.
  void enable_csp() {
    write_ok(od::kModesOfOperation, 0, 1, 8);
    nmt(co::NmtCommand::kStart);
    const std::int32_t p = sut_.position_actual_counts();
    cycle(0x0006, p);
    cycle(0x0007, p);
    cycle(0x000F, p);
    ASSERT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
  }
  static std::vector<can_frame> with_id(const std::vector<can_frame>& frames, canid_t id) {
    std::vector<can_frame> out;
    for (const can_frame& f : frames) {
      if (f.can_id == id) out.push_back(f);
    }
    return out;
  }
  static std::vector<std::uint16_t> emcy_codes(const std::vector<can_frame>& frames) {
    std::vector<std::uint16_t> out;
    for (const can_frame& f : frames) {
      co::Emcy e{};
      if (f.can_id == co::kCobEmcyBase + kNode && co::decode(f, e)) out.push_back(e.error_code);
    }
    return out;
  }
  /// Writes a mapping by the CiA 301 procedure: disable (COB-ID bit 31), sub0 = 0, entries,
  /// sub0 = n, enable with `cob`.
  void map_pdo(std::uint16_t communication, std::uint16_t mapping, std::uint32_t cob,
               const std::vector<std::uint32_t>& entries) {
    write_ok(communication, 1, 4, 0x80000000U | cob);
    write_ok(mapping, 0, 1, 0);
    for (std::size_t i = 0; i < entries.size(); ++i) {
      write_ok(mapping, static_cast<std::uint8_t>(i + 1), 4, entries[i]);
    }
    write_ok(mapping, 0, 1, static_cast<std::uint8_t>(entries.size()));
    write_ok(communication, 1, 4, cob);
  }
  static std::vector<std::uint8_t> emcy_registers(const std::vector<can_frame>& frames) {
    std::vector<std::uint8_t> out;
    for (const can_frame& f : frames) {
      co::Emcy e{};
      if (f.can_id == co::kCobEmcyBase + kNode && co::decode(f, e)) out.push_back(e.error_register);
    }
    return out;
  }
  static co::Tpdo1 tpdo1(const std::vector<can_frame>& frames) {
    co::Tpdo1 t{};
    for (const can_frame& f : frames) {
      if (co::decode(f, t)) return t;
    }
    ADD_FAILURE() << "no TPDO1 among " << frames.size() << " frames";
    return t;
  }

  std::int64_t now_ = 1'000 * kMs;
  Drive sut_{config()};
  std::vector<can_frame> boot_frames_;
  std::uint8_t sync_overflow_ = 0;  ///< 0x1019 as configured by the test
  std::uint8_t sync_counter_ = 0;
};

// ---- boot-up and NMT ------------------------------------------------------------------------

TEST_F(FakeDriveTest, SendsBootUpOnPowerOnAndEntersPreOperational) {
  const std::vector<can_frame>& out = boot_frames_;
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out[0].can_id, 0x700U + kNode);
  ASSERT_EQ(out[0].len, 1);
  EXPECT_EQ(out[0].data[0], 0x00);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kPreOperational);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(sut_.statusword() & 0x4F, 0x40);
}

TEST(FakeDriveBoot, BootUpWaitsForTheBootDelay) {
  DriveSpec c;
  c.node_id = 5;
  c.boot_delay_ns = 50 * kMs;
  Drive sut{c};
  sut.power_on(0);
  can_frame f{};
  EXPECT_FALSE(sut.pop_tx(0, f));
  EXPECT_EQ(sut.next_deadline_ns(), 50 * kMs);
  sut.on_tick(49 * kMs);
  EXPECT_FALSE(sut.pop_tx(49 * kMs, f));
  sut.on_tick(50 * kMs);
  ASSERT_TRUE(sut.pop_tx(50 * kMs, f));
  EXPECT_EQ(f.can_id, 0x705U);
  EXPECT_EQ(f.data[0], 0x00);
}

TEST(FakeDriveConfig, RejectsBadNodeIdAndMotorParameters) {
  DriveSpec c;
  c.node_id = 0;
  EXPECT_THROW(Drive{c}, std::invalid_argument);
  c.node_id = 128;
  EXPECT_THROW(Drive{c}, std::invalid_argument);
  c.node_id = 1;
  c.motor.max_velocity_counts_per_s = -1;
  EXPECT_THROW(Drive{c}, std::invalid_argument);
  c.motor = {};
  c.tpdo2_every_n_syncs = 0;
  EXPECT_THROW(Drive{c}, std::invalid_argument);
}

TEST_F(FakeDriveTest, NmtStartStopPreOperationalChangeTheHeartbeatState) {
  drain();
  write_ok(od::kProducerHeartbeatTime, 0, 2, 100);
  nmt(co::NmtCommand::kStart);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kOperational);
  std::vector<can_frame> hb = with_id(advance(100 * kMs), 0x700 + kNode);
  ASSERT_EQ(hb.size(), 1U);
  EXPECT_EQ(hb[0].data[0], 0x05);

  nmt(co::NmtCommand::kStop);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kStopped);
  hb = with_id(advance(100 * kMs), 0x700 + kNode);
  ASSERT_EQ(hb.size(), 1U);
  EXPECT_EQ(hb[0].data[0], 0x04);
  // Stopped: SDO requests are not answered, SYNC gives no TPDO.
  can_frame req{};
  co::encode(co::Sdo{kNode, co::SdoKind::kUploadRequest, od::kDeviceType, 0, 0, 0}, req);
  EXPECT_TRUE(feed(req).empty());
  EXPECT_TRUE(sync().empty());

  nmt(co::NmtCommand::kEnterPreOperational);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kPreOperational);
  hb = with_id(advance(100 * kMs), 0x700 + kNode);
  ASSERT_EQ(hb.size(), 1U);
  EXPECT_EQ(hb[0].data[0], 0x7F);
}

TEST_F(FakeDriveTest, NmtForAnotherNodeIsIgnoredAndBroadcastIsObeyed) {
  nmt(co::NmtCommand::kStart, kNode + 1);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kPreOperational);
  nmt(co::NmtCommand::kStart, 0);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kOperational);
}

TEST_F(FakeDriveTest, ResetNodeRestoresEveryDefaultAndBootsAgain) {
  drain();
  write_ok(od::kProducerHeartbeatTime, 0, 2, 50);
  drain();
  write_ok(od::kModesOfOperation, 0, 1, 8);
  nmt(co::NmtCommand::kStart);
  const std::vector<can_frame> out = nmt(co::NmtCommand::kResetNode);
  ASSERT_EQ(with_id(out, 0x700 + kNode).size(), 1U);
  EXPECT_EQ(with_id(out, 0x700 + kNode)[0].data[0], 0x00);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kPreOperational);
  EXPECT_EQ(read(od::kProducerHeartbeatTime, 0).value, 0U);
  EXPECT_EQ(read(od::kModesOfOperation, 0).value, 0U);
  EXPECT_EQ(sut_.counters().boot_ups, 2U);
}

TEST_F(FakeDriveTest, ResetCommunicationKeepsTheProfileObjects) {
  write_ok(od::kProducerHeartbeatTime, 0, 2, 50);
  write_ok(od::kModesOfOperation, 0, 1, 8);
  drain();
  const std::vector<can_frame> out = nmt(co::NmtCommand::kResetCommunication);
  ASSERT_EQ(with_id(out, 0x700 + kNode).size(), 1U);
  EXPECT_EQ(read(od::kProducerHeartbeatTime, 0).value, 0U);
  EXPECT_EQ(read(od::kModesOfOperation, 0).value, 8U);
  EXPECT_EQ(read(od::kModesOfOperationDisplay, 0).value, 8U);
}

TEST_F(FakeDriveTest, HeartbeatProducerKeepsItsPeriod) {
  drain();
  const std::vector<can_frame> first = [&] {
    can_frame f{};
    co::encode(co::Sdo{kNode, co::SdoKind::kDownloadRequest, od::kProducerHeartbeatTime, 0, 2, 20},
               f);
    sut_.on_frame(f, now_);
    return drain();
  }();
  // The write is answered and a heartbeat goes out at once.
  ASSERT_EQ(with_id(first, 0x700 + kNode).size(), 1U);
  const std::int64_t t0 = now_;
  std::vector<std::int64_t> times;
  for (int i = 0; i < 200; ++i) {
    now_ += kMs;
    sut_.on_tick(now_);
    for (const can_frame& f : drain()) {
      if (f.can_id == 0x700U + kNode) times.push_back(now_ - t0);
    }
  }
  ASSERT_EQ(times.size(), 10U);
  for (std::size_t i = 0; i < times.size(); ++i)
    EXPECT_EQ(times[i], static_cast<std::int64_t>(i + 1) * 20 * kMs);
}

// ---- SDO server ------------------------------------------------------------------------------

TEST_F(FakeDriveTest, SdoReadsMandatoryObjects) {
  co::Sdo r = read(od::kDeviceType, 0);
  EXPECT_EQ(r.kind, co::SdoKind::kUploadResponse);
  EXPECT_EQ(r.size, 4);
  EXPECT_EQ(r.value, 0x00020192U);
  r = read(od::kErrorRegister, 0);
  EXPECT_EQ(r.size, 1);
  EXPECT_EQ(r.value, 0U);
  EXPECT_EQ(read(od::kIdentity, 0).value, 4U);
  EXPECT_EQ(read(od::kIdentity, 1).value, DriveSpec{}.identity.vendor_id);
  EXPECT_EQ(read(od::kIdentity, 2).value, DriveSpec{}.identity.product_code);
  EXPECT_EQ(read(od::kIdentity, 3).value, DriveSpec{}.identity.revision);
  EXPECT_EQ(read(od::kIdentity, 4).value, 1000U + kNode);
  r = read(od::kStatusword, 0);
  EXPECT_EQ(r.size, 2);
  EXPECT_EQ(r.value & 0x4F, 0x40U);
  EXPECT_EQ(read(od::kSupportedDriveModes, 0).value & 0x80, 0x80U);
}

// The device name (0x1008) is longer than 4 bytes: a segmented upload, 7 bytes a segment with
// alternating toggles; a wrong toggle is aborted with 0x05030000.
TEST_F(FakeDriveTest, SdoUploadsTheDeviceNameInSegments) {
  const co::Sdo init = read(od::kDeviceName, 0);
  ASSERT_EQ(init.kind, co::SdoKind::kUploadSegmented);
  const std::string expected = DriveSpec{}.identity.device_name.data();
  EXPECT_EQ(init.value, expected.size());  // size indicated
  std::string got;
  bool toggle = false;
  for (int i = 0; i < 20; ++i) {
    can_frame f{};
    co::encode_segment_request(co::SdoSegment{kNode, toggle}, f);
    const auto out = with_id(feed(f), co::kCobSdoResponseBase + kNode);
    ASSERT_EQ(out.size(), 1U);
    co::SdoSegment seg{};
    ASSERT_TRUE(co::decode_segment_response(out[0], seg));
    EXPECT_EQ(seg.toggle, toggle);
    got.append(reinterpret_cast<const char*>(seg.data.data()), seg.length);
    if (seg.last) break;
    EXPECT_EQ(seg.length, 7U);
    toggle = !toggle;
  }
  EXPECT_EQ(got, expected);
  // A segment out of turn is aborted.
  EXPECT_EQ(read(od::kDeviceName, 0).kind, co::SdoKind::kUploadSegmented);
  can_frame f{};
  co::encode_segment_request(co::SdoSegment{kNode, true}, f);  // the first must be toggle 0
  const auto out = with_id(feed(f), co::kCobSdoResponseBase + kNode);
  ASSERT_EQ(out.size(), 1U);
  co::Sdo abort{};
  ASSERT_TRUE(co::decode(out[0], abort));
  EXPECT_EQ(abort.kind, co::SdoKind::kAbortByServer);
  EXPECT_EQ(abort.value, co::kSdoAbortToggle);
}

TEST_F(FakeDriveTest, SdoAbortCodes) {
  co::Sdo r = read(0x2000, 0);
  EXPECT_EQ(r.kind, co::SdoKind::kAbortByServer);
  EXPECT_EQ(r.index, 0x2000);
  EXPECT_EQ(r.value, 0x06020000U);
  r = read(od::kIdentity, 9);
  EXPECT_EQ(r.kind, co::SdoKind::kAbortByServer);
  EXPECT_EQ(r.value, 0x06090011U);
  EXPECT_EQ(write(od::kDeviceType, 0, 4, 1).value, 0x06010002U);
  EXPECT_EQ(write(od::kStatusword, 0, 2, 1).value, 0x06010002U);
  EXPECT_EQ(write(od::kControlword, 0, 4, 6).value, 0x06070010U);
  EXPECT_EQ(write(od::kModesOfOperation, 0, 1, 1).value, 0x06090030U);  // PP not supported
  EXPECT_EQ(write(od::kSyncCounterOverflow, 0, 1, 1).value, 0x06090030U);
  EXPECT_EQ(write(0x2000, 0, 4, 1).value, 0x06020000U);
  EXPECT_EQ(sut_.counters().sdo_aborts, 8U);
  // A command specifier the server does not know: 0x05040001.
  can_frame f{};
  f.can_id = co::kCobSdoRequestBase + kNode;
  f.len = 8;
  f.data[0] = 0xE0;
  f.data[1] = 0x00;
  f.data[2] = 0x10;
  const std::vector<can_frame> out = feed(f);
  ASSERT_EQ(out.size(), 1U);
  co::Sdo abort{};
  ASSERT_TRUE(co::decode(out[0], abort));
  EXPECT_EQ(abort.kind, co::SdoKind::kAbortByServer);
  EXPECT_EQ(abort.value, 0x05040001U);
}

TEST_F(FakeDriveTest, SdoWriteWithoutSizeIndicatedIsAccepted) {
  can_frame f{};
  f.can_id = co::kCobSdoRequestBase + kNode;
  f.len = 8;
  f.data[0] = 0x22;  // expedited, size not indicated
  f.data[1] = 0x17;
  f.data[2] = 0x10;
  f.data[4] = 0x64;
  const std::vector<can_frame> out = feed(f);
  ASSERT_GE(out.size(), 1U);
  co::Sdo r{};
  ASSERT_TRUE(co::decode(out[0], r));
  EXPECT_EQ(r.kind, co::SdoKind::kDownloadResponse);
  EXPECT_EQ(read(od::kProducerHeartbeatTime, 0).value, 100U);
}

// CiA 402 lets 0x6060 change in any state, also Operation enabled (README): the axis holds
// where it is, statusword bit 12 follows the mode.
TEST_F(FakeDriveTest, ModeOfOperationIsMirroredAndMayChangeWhileEnabled) {
  write_ok(od::kModesOfOperation, 0, 1, 8);
  EXPECT_EQ(read(od::kModesOfOperationDisplay, 0).value, 8U);
  enable_csp();
  const std::int32_t p0 = sut_.position_actual_counts();
  write_ok(od::kModesOfOperation, 0, 1, 0);
  EXPECT_EQ(read(od::kModesOfOperationDisplay, 0).value, 0U);
  EXPECT_EQ(tpdo1(cycle(0x000F, p0 + 5000)).statusword & 0x1000, 0) << "not following";
  advance(50 * kMs);
  EXPECT_EQ(sut_.position_actual_counts(), p0) << "no CSP target without CSP";
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
  write_ok(od::kModesOfOperation, 0, 1, 8);
  EXPECT_EQ(sut_.position_actual_counts(), p0) << "the switch itself moves nothing";
  EXPECT_NE(tpdo1(cycle(0x000F, p0 + 500)).statusword & 0x1000, 0);
  advance(200 * kMs);
  EXPECT_NEAR(sut_.position_actual_counts(), p0 + 500, 1);
  EXPECT_EQ(write(od::kModesOfOperation, 0, 1, 1).value, 0x06090030U) << "PP not supported";
  EXPECT_EQ(write(od::kInterpolationTimePeriod, 1, 1, 4).value, 0x08000022U);
  EXPECT_EQ(write(od::kTpdo1Communication, 2, 1, 2).value, 0x08000022U);  // Operational
}

TEST_F(FakeDriveTest, SyncCounterOverflowOnlyWhileCyclePeriodIsZero) {
  write_ok(od::kCommunicationCyclePeriod, 0, 4, 1000);
  EXPECT_EQ(write(od::kSyncCounterOverflow, 0, 1, 10).value, 0x08000022U);
  write_ok(od::kCommunicationCyclePeriod, 0, 4, 0);
  write_ok(od::kSyncCounterOverflow, 0, 1, 10);
}

TEST_F(FakeDriveTest, ConfigurationObjectsTheMasterWritesReadBack) {
  write_ok(od::kInterpolationTimePeriod, 1, 1, 4);
  write_ok(od::kInterpolationTimePeriod, 2, 1, static_cast<std::uint8_t>(-3));
  write_ok(od::kFollowingErrorWindow, 0, 4, 5000);
  write_ok(od::kFollowingErrorTimeout, 0, 2, 20);
  write_ok(od::kAbortConnectionOption, 0, 2, 3);
  write_ok(od::kQuickStopOption, 0, 2, 6);
  write_ok(od::kConsumerHeartbeatTime, 1, 4, (0x7FU << 16) | 300U);
  write_ok(od::kTpdo2Communication, 2, 1, 4);
  EXPECT_EQ(read(od::kInterpolationTimePeriod, 1).value, 4U);
  EXPECT_EQ(read(od::kInterpolationTimePeriod, 2).value, 0xFDU);
  EXPECT_EQ(read(od::kFollowingErrorWindow, 0).value, 5000U);
  EXPECT_EQ(read(od::kConsumerHeartbeatTime, 1).value, (0x7FU << 16) | 300U);
  EXPECT_EQ(write(od::kAbortConnectionOption, 0, 2, 7).value, 0x06090030U);
  EXPECT_EQ(write(od::kQuickStopOption, 0, 2, 3).value, 0x06090030U);
  EXPECT_EQ(write(od::kInterpolationTimePeriod, 2, 1, 2).value, 0x06090030U);
  // Mapping only by the CiA 301 procedure: disable, sub0 = 0, entries, sub0 = n, enable.
  EXPECT_EQ(write(od::kTpdo1Mapping, 0, 1, 0).value, 0x06010000U) << "PDO still valid";
  write_ok(od::kTpdo1Communication, 1, 4, 0x80000000U | (0x180U + kNode));
  EXPECT_EQ(write(od::kTpdo1Mapping, 1, 4, 0x60410010).value, 0x06010000U) << "sub0 != 0";
  write_ok(od::kTpdo1Mapping, 0, 1, 0);
  write_ok(od::kTpdo1Mapping, 1, 4, 0x60410010);
  write_ok(od::kTpdo1Mapping, 2, 4, 0x60640020);
  EXPECT_EQ(write(od::kTpdo1Mapping, 3, 4, 0x20000020).value, 0x06020000U) << "no such object";
  EXPECT_EQ(write(od::kTpdo1Mapping, 3, 4, 0x60650020).value, 0x06040041U) << "not mappable";
  EXPECT_EQ(write(od::kTpdo1Mapping, 3, 4, 0x100A0000).value, 0x06040041U) << "a string";
  EXPECT_EQ(write(od::kTpdo1Mapping, 3, 4, 0x60410020).value, 0x06040041U) << "wrong length";
  EXPECT_EQ(write(od::kTpdo1Mapping, 0, 1, 3).value, 0x06020000U) << "sub3 is empty";
  write_ok(od::kTpdo1Mapping, 3, 4, 0x606C0020);
  EXPECT_EQ(write(od::kTpdo1Mapping, 0, 1, 3).value, 0x06040042U) << "80 bits";
  EXPECT_EQ(write(od::kTpdo1Mapping, 0, 1, 9).value, 0x06040042U) << "8 entries at most";
  write_ok(od::kTpdo1Mapping, 0, 1, 2);
  write_ok(od::kTpdo1Communication, 1, 4, 0x180U + kNode);
  // An RPDO takes writable mappable objects only.
  write_ok(od::kRpdo1Communication, 1, 4, 0x80000000U | (0x200U + kNode));
  write_ok(od::kRpdo1Mapping, 0, 1, 0);
  EXPECT_EQ(write(od::kRpdo1Mapping, 1, 4, 0x60410010).value, 0x06040041U) << "statusword";
  EXPECT_EQ(write(od::kRpdo1Mapping, 1, 4, 0x60640020).value, 0x06040041U) << "position actual";
  write_ok(od::kRpdo1Mapping, 0, 1, 1);  // the case: controlword only
  write_ok(od::kRpdo1Communication, 1, 4, 0x200U + kNode);
}

// ---- CiA 402 state machine -------------------------------------------------------------------

TEST_F(FakeDriveTest, EnableSequenceReportsTheTableStatuswords) {
  write_ok(od::kModesOfOperation, 0, 1, 8);
  nmt(co::NmtCommand::kStart);
  drain();
  EXPECT_EQ(tpdo1(cycle(0x0000, 0)).statusword, 0x0240);  // Switch on disabled + remote
  EXPECT_EQ(tpdo1(cycle(0x0006, 0)).statusword, 0x0231);  // Ready to switch on
  EXPECT_EQ(tpdo1(cycle(0x0007, 0)).statusword, 0x0233);  // Switched on
  EXPECT_EQ(tpdo1(cycle(0x000F, 0)).statusword, 0x1237);  // Operation enabled + following target
  EXPECT_EQ(tau::cia402::decode_power_state(0x1237), PowerState::kOperationEnabled);
  EXPECT_EQ(tpdo1(cycle(0x0007, 0)).statusword, 0x0233);  // 5: disable operation
  EXPECT_EQ(tpdo1(cycle(0x0006, 0)).statusword, 0x0231);  // 6: shutdown
  EXPECT_EQ(tpdo1(cycle(0x000F, 0)).statusword, 0x1237);  // 3+4 directly
  EXPECT_EQ(tpdo1(cycle(0x0006, 0)).statusword, 0x0231);  // 8: shutdown from enabled
  cycle(0x000F, 0);
  EXPECT_EQ(tpdo1(cycle(0x0000, 0)).statusword, 0x0240);  // 9: disable voltage
}

TEST_F(FakeDriveTest, WithoutCspModeOperationEnabledDoesNotFollowTheTarget) {
  nmt(co::NmtCommand::kStart);
  cycle(0x0006, 0);
  cycle(0x0007, 0);
  const co::Tpdo1 t = tpdo1(cycle(0x000F, 0));
  EXPECT_EQ(t.statusword & 0x6F, 0x27);
  EXPECT_EQ(t.statusword & 0x1000, 0);
  cycle(0x000F, 1000);
  advance(100 * kMs);
  EXPECT_EQ(sut_.position_actual_counts(), 0);
}

TEST_F(FakeDriveTest, ControlwordWithoutSyncHasNoEffect) {
  enable_csp();
  rpdo(0x0007, 0);
  advance(50 * kMs);
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
  sync();
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchedOn);
}

TEST_F(FakeDriveTest, FaultResetActsOnlyOnTheRisingEdgeOfBit7) {
  enable_csp();
  sut_.inject(tau::fake::InjectFault{0x2310, false}, now_);
  advance(10 * kMs);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  EXPECT_EQ(sut_.statusword() & 0x4F, 0x08);
  // Bit 7 held high: one edge, one reset.
  cycle(0x0080, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
  sut_.inject(tau::fake::InjectFault{0x2310, false}, now_);
  advance(10 * kMs);
  cycle(0x0080, 0);
  cycle(0x0080, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault) << "bit 7 never fell: no new edge";
  cycle(0x0000, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  cycle(0x0080, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(read(od::kErrorCode, 0).value, 0U);
}

TEST_F(FakeDriveTest, QuickStopRampsDownThenDisablesWithOption2) {
  enable_csp();
  std::int32_t target = sut_.position_actual_counts();
  for (int i = 0; i < 200; ++i) cycle(0x000F, target += 1000);  // 1e6 counts/s
  ASSERT_GT(sut_.velocity_actual_counts_per_s(), 500'000);
  const co::Tpdo1 t = tpdo1(cycle(0x0002, target));
  EXPECT_EQ(t.statusword & 0x6F, 0x07) << "Quick stop active while braking";
  advance(100 * kMs);
  EXPECT_EQ(sut_.velocity_actual_counts_per_s(), 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
}

TEST_F(FakeDriveTest, QuickStopOption6StaysAndReenablesWithTransition16) {
  write_ok(od::kQuickStopOption, 0, 2, 6);
  enable_csp();
  cycle(0x0002, sut_.position_actual_counts());
  advance(50 * kMs);
  EXPECT_EQ(sut_.power_state(), PowerState::kQuickStopActive);
  EXPECT_EQ(sut_.statusword() & 0x6F, 0x07);
  cycle(0x000F, sut_.position_actual_counts());
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
}

// ---- safe torque off -------------------------------------------------------------------------

constexpr std::uint16_t kStoBit = 1U << tau::fake::kStatuswordStoBit;

TEST_F(FakeDriveTest, StoRefusesSwitchOnAndReportsVoltageDisabledInReadyToSwitchOn) {
  write_ok(od::kModesOfOperation, 0, 1, 8);
  nmt(co::NmtCommand::kStart);
  sut_.inject(tau::fake::SafeTorqueOff{true}, now_);
  EXPECT_TRUE(sut_.sto_active());
  EXPECT_EQ(tpdo1(cycle(0x0006, 0)).statusword, 0x0221 | kStoBit)
      << "Ready to switch on, bit 4 (voltage enabled) low, STO bit high";
  EXPECT_EQ(tpdo1(cycle(0x0007, 0)).statusword, 0x0221 | kStoBit) << "Switch on not honoured";
  EXPECT_EQ(tpdo1(cycle(0x000F, 0)).statusword, 0x0221 | kStoBit) << "Enable operation neither";
  EXPECT_EQ(sut_.power_state(), PowerState::kReadyToSwitchOn);
  // Released: the normal sequence enables again.
  sut_.inject(tau::fake::SafeTorqueOff{false}, now_);
  EXPECT_EQ(tpdo1(cycle(0x0006, 0)).statusword, 0x0231);
  EXPECT_EQ(tpdo1(cycle(0x0007, 0)).statusword, 0x0233);
  EXPECT_EQ(tpdo1(cycle(0x000F, 0)).statusword, 0x1237);
}

TEST_F(FakeDriveTest, StoWhileEnabledDropsToSwitchOnDisabledAndTheAxisStaysWhereItIs) {
  enable_csp();
  std::int32_t target = sut_.position_actual_counts();
  for (int i = 0; i < 200; ++i) cycle(0x000F, target += 1000);  // 1e6 counts/s
  ASSERT_GT(sut_.velocity_actual_counts_per_s(), 500'000);
  sut_.inject(tau::fake::SafeTorqueOff{true}, now_);
  const std::int32_t at_sto = sut_.position_actual_counts();
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(sut_.velocity_actual_counts_per_s(), 0) << "no torque: no motion";
  EXPECT_EQ(sut_.statusword() & (0x4F | tau::cia402::kSwVoltageEnabled), 0x40);
  EXPECT_NE(sut_.statusword() & kStoBit, 0);
  // The master keeps asking for enable and moving the target: nothing follows.
  for (int i = 0; i < 50; ++i) {
    const std::uint16_t cw = i % 3 == 0 ? 0x0006 : (i % 3 == 1 ? 0x0007 : 0x000F);
    cycle(cw, target += 1000);
  }
  EXPECT_EQ(sut_.position_actual_counts(), at_sto);
  EXPECT_NE(sut_.power_state(), PowerState::kSwitchedOn);
  EXPECT_NE(sut_.power_state(), PowerState::kOperationEnabled);
  // Released: enabled again from where it stands, no jump.
  sut_.inject(tau::fake::SafeTorqueOff{false}, now_);
  cycle(0x0006, at_sto);
  cycle(0x0007, at_sto);
  EXPECT_EQ(tpdo1(cycle(0x000F, at_sto)).statusword, 0x1237);
  advance(20 * kMs);
  EXPECT_EQ(sut_.position_actual_counts(), at_sto);
}

TEST_F(FakeDriveTest, StoSurvivesADropOutAndClearReleasesIt) {
  sut_.inject(tau::fake::SafeTorqueOff{true}, now_);
  sut_.inject(tau::fake::DropOut{20}, now_);
  advance(30 * kMs);
  EXPECT_TRUE(sut_.online());
  EXPECT_TRUE(sut_.sto_active()) << "an external input: power cycling the drive keeps it";
  sut_.inject(tau::fake::ClearInjections{}, now_);
  EXPECT_FALSE(sut_.sto_active());
  EXPECT_EQ(sut_.statusword() & kStoBit, 0);
}

// ---- CSP and the motor model -----------------------------------------------------------------

TEST_F(FakeDriveTest, TargetTakesEffectAtTheNextSync) {
  enable_csp();
  const std::int32_t p0 = sut_.position_actual_counts();
  rpdo(0x000F, p0 + 500);
  advance(5 * kMs);
  EXPECT_EQ(sut_.latched_target_counts(), p0);
  EXPECT_EQ(sut_.position_actual_counts(), p0) << "the axis must not move before the SYNC";
  const std::uint64_t n = sut_.sync_count();
  // The TPDO of this SYNC carries the position sampled at the SYNC (still p0).
  EXPECT_EQ(tpdo1(sync()).position_actual, p0);
  EXPECT_EQ(sut_.latched_target_counts(), p0 + 500);
  advance(20 * kMs);  // feed-forward plus two time constants of the loop: most of the way
  EXPECT_GT(sut_.position_actual_counts(), p0 + 400);
  EXPECT_LE(sut_.position_actual_counts(), p0 + 500) << "no overshoot";
  advance(100 * kMs);
  EXPECT_NEAR(sut_.position_actual_counts(), p0 + 500, 1);
  tau::fake::TargetRecord rec{};
  std::vector<tau::fake::TargetRecord> log;
  while (sut_.pop_target_record(rec)) log.push_back(rec);
  ASSERT_FALSE(log.empty());
  EXPECT_EQ(log.back().target_counts, p0 + 500);
  EXPECT_EQ(log.back().sync_count, n + 1);
  EXPECT_FALSE(log.back().superseded);
}

TEST_F(FakeDriveTest, OnlyTheLastTargetBeforeASyncCounts) {
  enable_csp();
  tau::fake::TargetRecord rec{};
  while (sut_.pop_target_record(rec)) {
  }
  const std::int32_t p0 = sut_.position_actual_counts();
  rpdo(0x000F, p0 + 100);
  rpdo(0x000F, p0 + 200);
  sync();
  EXPECT_EQ(sut_.latched_target_counts(), p0 + 200);
  ASSERT_TRUE(sut_.pop_target_record(rec));
  EXPECT_EQ(rec.target_counts, p0 + 100);
  EXPECT_TRUE(rec.superseded);
  ASSERT_TRUE(sut_.pop_target_record(rec));
  EXPECT_EQ(rec.target_counts, p0 + 200);
  EXPECT_FALSE(rec.superseded);
  EXPECT_EQ(rec.sync_count, sut_.sync_count());
}

TEST_F(FakeDriveTest, SyncCounterIsLoggedWithTheTarget) {
  write_ok(od::kSyncCounterOverflow, 0, 1, 5);
  sync_overflow_ = 5;
  enable_csp();  // 3 SYNCs: counters 1, 2, 3
  rpdo(0x000F, 42);
  sync();
  tau::fake::TargetRecord rec{};
  tau::fake::TargetRecord last{};
  while (sut_.pop_target_record(rec)) last = rec;
  EXPECT_EQ(last.target_counts, 42);
  EXPECT_EQ(last.sync_counter, 4);
}

TEST_F(FakeDriveTest, TracksARampWithABoundedLag) {
  write_ok(od::kFollowingErrorWindow, 0, 4, 0xFFFFFFFF);
  enable_csp();
  // 200 counts per 1 ms cycle = 200 000 counts/s, well inside the limits.
  std::int32_t target = sut_.position_actual_counts();
  for (int i = 0; i < 500; ++i) cycle(0x000F, target += 200);
  const double v = 200'000.0;
  const tau::fake::MotorParams p{};
  // Steady-state lag of the position loop with partial feed-forward: (1 - ff) v / kp,
  // plus the one-period interpolation delay of the demand.
  const double lag = static_cast<double>(target - sut_.position_actual_counts());
  const double expected = (1.0 - p.velocity_feedforward) * v / p.position_gain_per_s + 200.0;
  EXPECT_NEAR(lag, expected, 0.05 * expected);
  EXPECT_NEAR(sut_.velocity_actual_counts_per_s(), v, 0.01 * v);
}

TEST(MotorModel, RespectsVelocityAndAccelerationLimits) {
  tau::fake::MotorParams p;
  p.max_velocity_counts_per_s = 100'000;
  p.max_acceleration_counts_per_s2 = 1'000'000;
  tau::fake::MotorModel sut{p, 0.0};
  double v_prev = 0.0;
  double v_peak = 0.0;
  for (int i = 0; i < 2000; ++i) {  // 1 s in 0.5 ms steps towards a far target
    sut.step(1e9, 0.0, 500'000);
    const double v = sut.velocity_counts_per_s();
    EXPECT_LE(std::abs(v - v_prev), p.max_acceleration_counts_per_s2 * 0.5e-3 + 1e-6);
    v_peak = std::max(v_peak, v);
    v_prev = v;
  }
  EXPECT_NEAR(v_peak, p.max_velocity_counts_per_s, 1e-6);
  // Accelerating to vmax takes 0.1 s (5000 counts); then 0.9 s at vmax.
  EXPECT_NEAR(sut.position_counts(), 5'000.0 + 90'000.0, 1.0);
}

TEST(MotorModel, BrakesToRestAtTheAccelerationLimit) {
  tau::fake::MotorParams p;
  p.max_velocity_counts_per_s = 100'000;
  p.max_acceleration_counts_per_s2 = 1'000'000;
  tau::fake::MotorModel sut{p, 0.0};
  sut.step(1e9, 0.0, 1'000'000'000);
  const double x0 = sut.position_counts();
  sut.brake(50'000'000);  // 50 ms: not yet at rest (needs 100 ms)
  EXPECT_NEAR(sut.velocity_counts_per_s(), 50'000.0, 1e-6);
  sut.brake(60'000'000);
  EXPECT_TRUE(sut.at_rest());
  EXPECT_NEAR(sut.position_counts() - x0, 100'000.0 * 0.1 / 2.0, 1.0);  // v^2 / 2a
}

TEST(MotorModel, RejectsAnUnstableGain) {
  tau::fake::MotorParams p;
  p.position_gain_per_s = 5000;  // gain * 250 us = 1.25
  EXPECT_THROW(tau::fake::validate(p), std::invalid_argument);
  p = {};
  p.velocity_feedforward = 1.5;
  EXPECT_THROW(tau::fake::validate(p), std::invalid_argument);
}

TEST_F(FakeDriveTest, FollowingErrorBeyondTheWindowFaultsWithEmcy8611) {
  write_ok(od::kFollowingErrorWindow, 0, 4, 1000);
  write_ok(od::kFollowingErrorTimeout, 0, 2, 0);
  enable_csp();
  drain();
  const std::int32_t p0 = sut_.position_actual_counts();
  // A jump of 1 000 000 counts: the axis cannot follow within the window.
  std::vector<can_frame> out = cycle(0x000F, p0 + 1'000'000);
  for (int i = 0; i < 5; ++i) {
    for (const can_frame& f : cycle(0x000F, p0 + 1'000'000)) out.push_back(f);
  }
  const std::vector<std::uint16_t> codes = emcy_codes(out);
  ASSERT_EQ(codes.size(), 1U);
  EXPECT_EQ(codes[0], 0x8611);
  advance(200 * kMs);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  EXPECT_NE(sut_.statusword() & 0x2000, 0) << "bit 13 following error";
  EXPECT_EQ(read(od::kErrorCode, 0).value, 0x8611U);
  EXPECT_NE(read(od::kErrorRegister, 0).value, 0U);
  // Fault reset clears it and sends EMCY 0x0000.
  cycle(0x0000, 0);
  out = cycle(0x0080, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(sut_.statusword() & 0x2000, 0);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x0000});
}

TEST_F(FakeDriveTest, FollowingErrorShorterThanTheTimeoutIsTolerated) {
  write_ok(od::kFollowingErrorWindow, 0, 4, 1000);
  write_ok(od::kFollowingErrorTimeout, 0, 2, 50);
  enable_csp();
  const std::int32_t p0 = sut_.position_actual_counts();
  // 3000 counts in one cycle exceeds the window for a few ms only.
  for (int i = 0; i < 100; ++i) cycle(0x000F, p0 + 3000);
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
  EXPECT_NEAR(sut_.position_actual_counts(), p0 + 3000, 2);
  // A sustained error longer than 50 ms faults.
  for (int i = 0; i < 100; ++i) cycle(0x000F, p0 + 3000 + 1'000'000);
  EXPECT_NE(sut_.power_state(), PowerState::kOperationEnabled);
  EXPECT_EQ(sut_.error_code(), 0x8611);
}

TEST_F(FakeDriveTest, Tpdo2EveryNthSync) {
  write_ok(od::kTpdo2Communication, 2, 1, 4);
  enable_csp();
  int tpdo1_count = 0;
  int tpdo2_count = 0;
  for (int i = 0; i < 40; ++i) {
    for (const can_frame& f : cycle(0x000F, 0)) {
      if (f.can_id == 0x180U + kNode) ++tpdo1_count;
      if (f.can_id == 0x280U + kNode) {
        ++tpdo2_count;
        EXPECT_EQ(f.len, 8);
      }
    }
  }
  EXPECT_EQ(tpdo1_count, 40);
  EXPECT_EQ(tpdo2_count, 10);
}

TEST_F(FakeDriveTest, NoPdosOutsideOperational) {
  write_ok(od::kModesOfOperation, 0, 1, 8);
  drain();
  EXPECT_TRUE(sync().empty());
  rpdo(0x0006, 0);
  sync();
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled) << "RPDO ignored in Pre-operational";
}

TEST_F(FakeDriveTest, CspJumpIsLimitedByVelocityAndAcceleration) {
  write_ok(od::kFollowingErrorWindow, 0, 4, 0xFFFFFFFF);
  enable_csp();
  const tau::fake::MotorParams p{};
  const std::int32_t p0 = sut_.position_actual_counts();
  // A jump worth 1 s at full speed: reaching v_max takes v_max / a_max = 0.1 s.
  const auto jump = static_cast<std::int32_t>(p.max_velocity_counts_per_s);
  double v_prev = 0.0;
  double v_peak = 0.0;
  for (int i = 0; i < 300; ++i) {
    cycle(0x000F, p0 + jump);
    const double v = sut_.velocity_actual_counts_per_s();
    EXPECT_LE(v, p.max_velocity_counts_per_s + 1.0);
    EXPECT_LE(std::abs(v - v_prev), p.max_acceleration_counts_per_s2 * 1e-3 + 1.0);  // per 1 ms
    v_peak = std::max(v_peak, v);
    v_prev = v;
  }
  EXPECT_NEAR(v_peak, p.max_velocity_counts_per_s, 1.0) << "the limit is reached";
  advance(2000 * kMs);
  EXPECT_NEAR(sut_.position_actual_counts(), p0 + jump, 1);
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
}

TEST_F(FakeDriveTest, DisabledTpdoAndUnmappedRpdoAreNotUsed) {
  write_ok(od::kTpdo2Communication, 1, 4, 0x80000000U | (0x280U + kNode));
  write_ok(od::kTpdo2Communication, 2, 1, 1);
  EXPECT_EQ(write(od::kTpdo1Communication, 1, 4, 0x181).value, 0x06090030U) << "only 0x180+n";
  enable_csp();
  std::vector<can_frame> out;
  for (int i = 0; i < 5; ++i) {
    for (const can_frame& f : cycle(0x000F, 0)) out.push_back(f);
  }
  EXPECT_EQ(with_id(out, 0x180 + kNode).size(), 5U);
  EXPECT_TRUE(with_id(out, 0x280 + kNode).empty());
  nmt(co::NmtCommand::kEnterPreOperational);
  write_ok(od::kRpdo1Communication, 1, 4, 0x80000000U | (0x200U + kNode));
  write_ok(od::kRpdo1Mapping, 0, 1, 0);  // RPDO1 mapping disabled
  write_ok(od::kRpdo1Communication, 1, 4, 0x200U + kNode);
  nmt(co::NmtCommand::kStart);
  cycle(0x0007, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled) << "RPDO without mapping ignored";
}

TEST_F(FakeDriveTest, NmtStopWhileEnabledAppliesTheAbortConnectionOption) {
  enable_csp();
  drain();
  const std::vector<can_frame> out = nmt(co::NmtCommand::kStop);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x8100});
  advance(10 * kMs);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kStopped);
}

TEST_F(FakeDriveTest, HeartbeatLossWithErrorBehaviour2StopsTheNode) {
  write_ok(od::kConsumerHeartbeatTime, 1, 4, (0x7FU << 16) | 100U);
  write_ok(od::kErrorBehaviour, 1, 1, 2);
  write_ok(od::kAbortConnectionOption, 0, 2, 3);  // quick stop
  write_ok(od::kQuickStopOption, 0, 2, 6);        // and stay there
  enable_csp();
  can_frame hb{};
  co::encode(co::Heartbeat{0x7F, NmtState::kOperational}, hb);
  feed(hb);
  advance(150 * kMs);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kStopped);
  EXPECT_EQ(sut_.power_state(), PowerState::kQuickStopActive);
}

// ---- supervision -----------------------------------------------------------------------------

TEST_F(FakeDriveTest, HeartbeatConsumerTimeoutFaultsAndDropsToPreOperational) {
  write_ok(od::kConsumerHeartbeatTime, 1, 4, (0x7FU << 16) | 100U);
  enable_csp();
  drain();
  // Not monitored until the first heartbeat of node 0x7F.
  std::vector<can_frame> out = advance(300 * kMs);
  EXPECT_TRUE(emcy_codes(out).empty());
  can_frame hb{};
  co::encode(co::Heartbeat{0x7F, NmtState::kOperational}, hb);
  for (int i = 0; i < 5; ++i) {
    feed(hb);
    out = advance(50 * kMs);
    EXPECT_TRUE(emcy_codes(out).empty());
  }
  out = advance(60 * kMs);  // 110 ms since the last heartbeat
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x8130});
  EXPECT_EQ(sut_.nmt_state(), NmtState::kPreOperational);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  EXPECT_EQ(sut_.error_code(), 0x8130);
}

TEST_F(FakeDriveTest, HeartbeatConsumerTimeoutWithOption0OnlyReports) {
  write_ok(od::kConsumerHeartbeatTime, 1, 4, (0x7FU << 16) | 100U);
  write_ok(od::kAbortConnectionOption, 0, 2, 0);
  write_ok(od::kErrorBehaviour, 1, 1, 1);  // no NMT change
  enable_csp();
  can_frame hb{};
  co::encode(co::Heartbeat{0x7F, NmtState::kOperational}, hb);
  feed(hb);
  const std::vector<can_frame> out = advance(150 * kMs);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x8130});
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
  EXPECT_EQ(sut_.nmt_state(), NmtState::kOperational);
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0x11U);
  EXPECT_NE(sut_.statusword() & 0x0080, 0) << "warning bit while the error persists";
  // The master's heartbeat is back: error reset.
  EXPECT_EQ(emcy_codes(feed(hb)), std::vector<std::uint16_t>{0x0000});
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0U);
  EXPECT_EQ(sut_.statusword() & 0x0080, 0);
}

TEST_F(FakeDriveTest, HeartbeatConsumerOption2DisablesVoltage) {
  write_ok(od::kConsumerHeartbeatTime, 1, 4, (0x7FU << 16) | 100U);
  write_ok(od::kAbortConnectionOption, 0, 2, 2);
  enable_csp();
  can_frame hb{};
  co::encode(co::Heartbeat{0x7F, NmtState::kOperational}, hb);
  feed(hb);
  advance(150 * kMs);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
}

TEST_F(FakeDriveTest, SyncTimeoutSendsEmcy8100AndResetsAtTheNextSync) {
  write_ok(od::kCommunicationCyclePeriod, 0, 4, 1000);  // 1 ms -> timeout 1.5 ms
  write_ok(od::kAbortConnectionOption, 0, 2, 0);
  enable_csp();
  drain();
  std::vector<can_frame> out = advance(1 * kMs);
  EXPECT_TRUE(emcy_codes(out).empty());
  out = advance(2 * kMs);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x8100});
  out = sync();
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x0000});
}

TEST_F(FakeDriveTest, SyncTimeoutFaultsAnEnabledDriveWithOption1) {
  write_ok(od::kCommunicationCyclePeriod, 0, 4, 1000);
  enable_csp();
  advance(5 * kMs);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  EXPECT_EQ(sut_.error_code(), 0x8100);
}

TEST_F(FakeDriveTest, SyncOfTheWrongLengthIsRejectedWithEmcy8240) {
  enable_csp();
  drain();
  can_frame f{};
  co::encode(co::Sync{true, 1}, f);  // counter byte, but 0x1019 = 0
  const std::uint64_t n = sut_.sync_count();
  std::vector<can_frame> out = feed(f);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x8240});
  EXPECT_EQ(emcy_registers(out), std::vector<std::uint8_t>{0x11}) << "generic + communication";
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0x11U);
  EXPECT_TRUE(emcy_codes(feed(f)).empty()) << "one EMCY per occurrence";
  EXPECT_EQ(sut_.sync_count(), n);
  EXPECT_EQ(sut_.counters().malformed_received, 2U);
  out = sync();  // a good SYNC: the error is gone
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x0000});
  EXPECT_EQ(emcy_registers(out), std::vector<std::uint8_t>{0x00});
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0U);
  EXPECT_EQ(sut_.sync_count(), n + 1);
}

TEST_F(FakeDriveTest, RpdoOfTheWrongLengthIsRejectedWithEmcy8210) {
  enable_csp();
  drain();
  can_frame f{};
  co::encode(co::Rpdo1{kNode, 0x000F, 100}, f);
  f.len = 4;
  std::vector<can_frame> out = feed(f);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x8210});
  EXPECT_EQ(emcy_registers(out), std::vector<std::uint8_t>{0x11});
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0x11U);
  EXPECT_TRUE(emcy_codes(feed(f)).empty()) << "reported once until a good RPDO arrives";
  sync();
  EXPECT_NE(sut_.latched_target_counts(), 100);
  EXPECT_EQ(sut_.counters().malformed_received, 2U);
  out = rpdo(0x000F, sut_.position_actual_counts());
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x0000}) << "error reset";
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0U);
}

// CiA 301 allows a device to use the first bytes of a too-long RPDO: it does, with EMCY 0x8220.
TEST_F(FakeDriveTest, RpdoTooLongIsUsedWithEmcy8220) {
  enable_csp();
  drain();
  const std::int32_t p0 = sut_.position_actual_counts();
  can_frame f{};
  co::encode(co::Rpdo1{kNode, 0x000F, p0 + 300}, f);
  f.len = 8;
  std::vector<can_frame> out = feed(f);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x8220});
  EXPECT_EQ(emcy_registers(out), std::vector<std::uint8_t>{0x11});
  sync();
  EXPECT_EQ(sut_.latched_target_counts(), p0 + 300) << "its first 6 bytes are used";
  EXPECT_TRUE(emcy_codes(feed(f)).empty()) << "one EMCY per occurrence";
  out = rpdo(0x000F, p0 + 300);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x0000});
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0U);
}

TEST_F(FakeDriveTest, ForeignFramesAreIgnoredAndCounted) {
  nmt(co::NmtCommand::kStart);
  drain();
  const std::uint64_t before = sut_.counters().frames_ignored;
  can_frame f{};
  f.can_id = 0x123 | CAN_EFF_FLAG;
  f.len = 8;
  EXPECT_TRUE(feed(f).empty());
  f.can_id = co::kCobRpdo1Base + kNode + 1;  // another node's RPDO
  f.len = 6;
  EXPECT_TRUE(feed(f).empty());
  f.can_id = (co::kCobSdoRequestBase + kNode) | CAN_RTR_FLAG;
  f.len = 0;
  EXPECT_TRUE(feed(f).empty());
  f.can_id = CAN_ERR_FLAG | 0x040;
  f.len = 8;
  EXPECT_TRUE(feed(f).empty());
  EXPECT_EQ(sut_.counters().frames_ignored, before + 4);
}

// ---- fault injection -------------------------------------------------------------------------

TEST_F(FakeDriveTest, InjectedFaultSendsItsEmcyCode) {
  enable_csp();
  drain();
  sut_.inject(tau::fake::InjectFault{0x5530, false}, now_);
  EXPECT_EQ(emcy_codes(drain()), std::vector<std::uint16_t>{0x5530});
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  EXPECT_EQ(tpdo1(sync()).statusword & 0x4F, 0x08);
}

TEST_F(FakeDriveTest, LatchedFaultRefusesResetUntilCleared) {
  enable_csp();
  sut_.inject(tau::fake::InjectFault{0x4310, true}, now_);
  cycle(0x0000, 0);
  cycle(0x0080, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault);
  sut_.inject(tau::fake::ClearInjections{}, now_);
  cycle(0x0000, 0);
  cycle(0x0080, 0);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
}

TEST_F(FakeDriveTest, StopHeartbeatInjection) {
  write_ok(od::kProducerHeartbeatTime, 0, 2, 10);
  drain();
  EXPECT_EQ(with_id(advance(100 * kMs), 0x700 + kNode).size(), 10U);
  sut_.inject(tau::fake::StopHeartbeat{}, now_);
  EXPECT_TRUE(with_id(advance(100 * kMs), 0x700 + kNode).empty());
  sut_.inject(tau::fake::ClearInjections{}, now_);
  EXPECT_EQ(with_id(advance(100 * kMs), 0x700 + kNode).size(), 10U);
}

TEST_F(FakeDriveTest, SilenceStopsTpdosAndIgnoresTargets) {
  enable_csp();
  const std::int32_t p0 = sut_.position_actual_counts();
  sut_.inject(tau::fake::Silence{}, now_);
  EXPECT_TRUE(cycle(0x000F, p0 + 1000).empty());
  advance(50 * kMs);
  EXPECT_EQ(sut_.position_actual_counts(), p0);
  sut_.inject(tau::fake::ClearInjections{}, now_);
  EXPECT_EQ(with_id(cycle(0x000F, p0 + 1000), 0x180 + kNode).size(), 1U);
}

TEST_F(FakeDriveTest, IgnoreTargetHoldsPositionAndClearsBit12) {
  enable_csp();
  const std::int32_t p0 = sut_.position_actual_counts();
  sut_.inject(tau::fake::IgnoreTarget{}, now_);
  for (int i = 0; i < 20; ++i) cycle(0x000F, p0 + 100 * i);
  const co::Tpdo1 t = tpdo1(cycle(0x000F, p0 + 5000));
  EXPECT_EQ(t.statusword & 0x1000, 0);
  EXPECT_EQ(t.statusword & 0x6F, 0x27);
  EXPECT_EQ(t.position_actual, p0);
}

TEST_F(FakeDriveTest, DelayHoldsEveryResponseBack) {
  drain();
  sut_.inject(tau::fake::DelayResponses{20}, now_);
  can_frame req{};
  co::encode(co::Sdo{kNode, co::SdoKind::kUploadRequest, od::kDeviceType, 0, 0, 0}, req);
  EXPECT_TRUE(feed(req).empty());
  EXPECT_EQ(sut_.next_deadline_ns(), now_ + 20 * kMs);
  EXPECT_TRUE(advance(19 * kMs).empty());
  const std::vector<can_frame> out = advance(1 * kMs);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out[0].can_id, co::kCobSdoResponseBase + kNode);
}

TEST_F(FakeDriveTest, MalformedInjectionSendsBadFrames) {
  write_ok(od::kProducerHeartbeatTime, 0, 2, 10);
  enable_csp();
  drain();
  sut_.inject(tau::fake::SendMalformed{}, now_);
  const std::vector<can_frame> out = cycle(0x000F, sut_.position_actual_counts());
  const std::vector<can_frame> t1 = with_id(out, 0x180 + kNode);
  ASSERT_EQ(t1.size(), 1U);
  EXPECT_EQ(t1[0].len, 5);
  EXPECT_EQ(with_id(out, (0x180 + kNode) | CAN_EFF_FLAG).size(), 1U);
  EXPECT_EQ(with_id(out, (0x180 + kNode) | CAN_RTR_FLAG).size(), 1U);
  const std::vector<can_frame> hb = with_id(advance(10 * kMs), 0x700 + kNode);
  ASSERT_FALSE(hb.empty());
  EXPECT_EQ(hb[0].len, 2);
  co::Tpdo1 t{};
  EXPECT_FALSE(co::decode(t1[0], t)) << "the master's codec must reject it";
}

TEST_F(FakeDriveTest, DropOutAndComeBackWithBootUp) {
  write_ok(od::kProducerHeartbeatTime, 0, 2, 10);
  enable_csp();
  drain();
  sut_.inject(tau::fake::DropOut{100}, now_);
  EXPECT_FALSE(sut_.online());
  can_frame req{};
  co::encode(co::Sdo{kNode, co::SdoKind::kUploadRequest, od::kDeviceType, 0, 0, 0}, req);
  EXPECT_TRUE(feed(req).empty());
  EXPECT_TRUE(sync().empty());
  EXPECT_TRUE(advance(99 * kMs).empty());
  const std::vector<can_frame> out = advance(1 * kMs);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out[0].can_id, 0x700U + kNode);
  EXPECT_EQ(out[0].data[0], 0x00);
  EXPECT_TRUE(sut_.online());
  EXPECT_EQ(sut_.nmt_state(), NmtState::kPreOperational);
  EXPECT_EQ(sut_.power_state(), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(read(od::kProducerHeartbeatTime, 0).value, 0U) << "configuration lost";
}

TEST_F(FakeDriveTest, DropOutUntilCleared) {
  EXPECT_EQ(sut_.counters().boot_ups, 1U);
  sut_.inject(tau::fake::DropOut{0}, now_);
  EXPECT_TRUE(advance(1000 * kMs).empty());
  sut_.inject(tau::fake::ClearInjections{}, now_);
  const std::vector<can_frame> out = drain();
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out[0].data[0], 0x00);
}

// ---- PDO mapping in force ------------------------------------------------------------------

TEST_F(FakeDriveTest, NonDefaultMappingsAreUsedByThePdos) {
  write_ok(od::kModesOfOperation, 0, 1, 8);
  // RPDO1 = controlword + target + mode (7 bytes), TPDO1 = statusword + position + mode
  // display (7 bytes), TPDO2 = error register + error code (3 bytes, every SYNC).
  map_pdo(od::kRpdo1Communication, od::kRpdo1Mapping, 0x200U + kNode,
          {0x60400010, 0x607A0020, 0x60600008});
  map_pdo(od::kTpdo1Communication, od::kTpdo1Mapping, 0x40000000U | (0x180U + kNode),
          {0x60410010, 0x60640020, 0x60610008});
  write_ok(od::kTpdo2Communication, 2, 1, 1);
  map_pdo(od::kTpdo2Communication, od::kTpdo2Mapping, 0x280U + kNode, {0x10010008, 0x603F0010});
  nmt(co::NmtCommand::kStart);
  const std::int32_t p0 = sut_.position_actual_counts();
  const auto rpdo7 = [&](std::uint16_t cw, std::int32_t target, std::int8_t mode) {
    can_frame f{};
    f.can_id = 0x200U + kNode;
    f.len = 7;
    co::put_u16(&f.data[0], cw);
    co::put_u32(&f.data[2], static_cast<std::uint32_t>(target));
    f.data[6] = static_cast<std::uint8_t>(mode);
    std::vector<can_frame> out = feed(f);
    for (const can_frame& g : advance(kMs)) out.push_back(g);
    for (const can_frame& g : sync()) out.push_back(g);
    return out;
  };
  rpdo7(0x0006, p0, 8);
  rpdo7(0x0007, p0, 8);
  std::vector<can_frame> out = rpdo7(0x000F, p0, 8);
  EXPECT_TRUE(emcy_codes(out).empty()) << "7 bytes is the length in force";
  ASSERT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
  std::vector<can_frame> t1 = with_id(out, 0x180 + kNode);
  ASSERT_EQ(t1.size(), 1U);
  ASSERT_EQ(t1[0].len, 7);
  EXPECT_EQ(co::get_u16(&t1[0].data[0]), 0x1237);
  EXPECT_EQ(static_cast<std::int32_t>(co::get_u32(&t1[0].data[2])), p0);
  EXPECT_EQ(t1[0].data[6], 8);
  std::vector<can_frame> t2 = with_id(out, 0x280 + kNode);
  ASSERT_EQ(t2.size(), 1U);
  ASSERT_EQ(t2[0].len, 3);
  EXPECT_EQ(t2[0].data[0], 0);
  // The mode through the RPDO: 0 leaves CSP (bit 12 off, 0x6061 = 0 in the TPDO).
  rpdo7(0x000F, p0, 0);
  t1 = with_id(rpdo7(0x000F, p0 + 1000, 0), 0x180 + kNode);
  ASSERT_EQ(t1.size(), 1U);
  EXPECT_EQ(t1[0].data[6], 0);
  EXPECT_EQ(co::get_u16(&t1[0].data[0]) & 0x1000, 0);
  // The default 6-byte RPDO is now too short: not processed.
  EXPECT_EQ(emcy_codes(rpdo(0x000F, p0)), std::vector<std::uint16_t>{0x8210});
  // An injected fault shows in TPDO2 (0x1001, 0x603F) at the next SYNC.
  sut_.inject(tau::fake::InjectFault{0x2310, false}, now_);
  t2 = with_id(sync(), 0x280 + kNode);
  ASSERT_EQ(t2.size(), 1U);
  EXPECT_NE(t2[0].data[0], 0);
  EXPECT_EQ(co::get_u16(&t2[0].data[1]), 0x2310);
}

TEST_F(FakeDriveTest, ControlwordOnlyRpdoKeepsTheTarget) {
  map_pdo(od::kRpdo1Communication, od::kRpdo1Mapping, 0x200U + kNode, {0x60400010});
  write_ok(od::kModesOfOperation, 0, 1, 8);
  nmt(co::NmtCommand::kStart);
  const auto cw_only = [&](std::uint16_t cw) {
    can_frame f{};
    f.can_id = 0x200U + kNode;
    f.len = 2;
    co::put_u16(&f.data[0], cw);
    feed(f);
    advance(kMs);
    return sync();
  };
  cw_only(0x0006);
  cw_only(0x0007);
  EXPECT_TRUE(emcy_codes(cw_only(0x000F)).empty());
  EXPECT_EQ(sut_.power_state(), PowerState::kOperationEnabled);
  const std::int32_t p0 = sut_.position_actual_counts();
  write_ok(od::kTargetPosition, 0, 4, static_cast<std::uint32_t>(p0 + 700));  // by SDO
  cw_only(0x000F);
  EXPECT_EQ(sut_.latched_target_counts(), p0 + 700);
  advance(200 * kMs);
  cw_only(0x000F);
  EXPECT_EQ(sut_.latched_target_counts(), p0 + 700) << "a controlword-only RPDO keeps it";
  EXPECT_NEAR(sut_.position_actual_counts(), p0 + 700, 1);
}

TEST_F(FakeDriveTest, RemappedCyclicPathDoesNotAllocate) {
  write_ok(od::kModesOfOperation, 0, 1, 8);
  map_pdo(od::kRpdo1Communication, od::kRpdo1Mapping, 0x200U + kNode,
          {0x60400010, 0x607A0020, 0x60600008});
  map_pdo(od::kTpdo1Communication, od::kTpdo1Mapping, 0x180U + kNode,
          {0x60410010, 0x60640020, 0x60610008});
  nmt(co::NmtCommand::kStart);
  drain();
  can_frame rx{};
  rx.can_id = 0x200U + kNode;
  rx.len = 7;
  rx.data[6] = 8;
  can_frame sy{};
  co::encode(co::Sync{}, sy);
  can_frame out{};
  std::size_t sent = 0;
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 300; ++i) {
    co::put_u16(&rx.data[0], i < 10 ? 0x0006 : 0x000F);
    sut_.on_frame(rx, now_);
    now_ += kMs;
    sut_.on_tick(now_);
    sut_.on_frame(sy, now_);
    while (sut_.pop_tx(now_, out)) ++sent;
    tau::fake::TargetRecord rec{};
    while (sut_.pop_target_record(rec)) {
    }
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_GE(sent, 300U);
}

// ---- synchronous window 0x1007 -----------------------------------------------------------------

TEST_F(FakeDriveTest, RpdoOutsideTheSyncWindowIsDiscarded) {
  write_ok(od::kSyncWindowLength, 0, 4, 500);  // us
  enable_csp();
  const std::int32_t p0 = sut_.position_actual_counts();
  sync();
  advance(kMs);  // 1 ms after the SYNC: the window closed at 0.5 ms
  rpdo(0x000F, p0 + 100);
  sync();
  EXPECT_EQ(sut_.latched_target_counts(), p0) << "discarded";
  EXPECT_EQ(sut_.counters().rpdos_outside_window, 1U);
  now_ += 200'000;  // 0.2 ms after the SYNC: inside
  sut_.on_tick(now_);
  rpdo(0x000F, p0 + 100);
  advance(kMs);
  sync();
  EXPECT_EQ(sut_.latched_target_counts(), p0 + 100);
  EXPECT_EQ(sut_.counters().rpdos_outside_window, 1U);
}

TEST_F(FakeDriveTest, TpdoNotSentWithinTheSyncWindowIsDropped) {
  write_ok(od::kSyncWindowLength, 0, 4, 500);
  enable_csp();
  drain();
  sut_.inject(tau::fake::DelayResponses{1}, now_);  // every frame 1 ms late: past the window
  sync();
  const std::vector<can_frame> late = advance(5 * kMs);
  EXPECT_TRUE(with_id(late, 0x180 + kNode).empty());
  EXPECT_EQ(sut_.counters().tpdos_outside_window, 1U);
  sut_.inject(tau::fake::ClearInjections{}, now_);
  write_ok(od::kSyncWindowLength, 0, 4, 0);  // no window: the late TPDO goes out
  sut_.inject(tau::fake::DelayResponses{1}, now_);
  sync();
  EXPECT_EQ(with_id(advance(5 * kMs), 0x180 + kNode).size(), 1U);
}

// A SYNC timeout that faulted the drive is one occurrence: further gaps while the error
// persists (in Fault) send no further EMCY 0x8100; after fault reset a new gap is a new one.
TEST_F(FakeDriveTest, SyncTimeoutIsReportedOncePerOccurrence) {
  write_ok(od::kCommunicationCyclePeriod, 0, 4, 1000);
  enable_csp();
  drain();
  std::vector<std::uint16_t> codes = emcy_codes(advance(5 * kMs));
  EXPECT_EQ(codes, std::vector<std::uint16_t>{0x8100});
  ASSERT_EQ(sut_.power_state(), PowerState::kFault);
  codes.clear();
  for (int gap = 0; gap < 6; ++gap) {  // SYNC, then a gap, six times
    for (const std::uint16_t c : emcy_codes(sync())) codes.push_back(c);
    for (const std::uint16_t c : emcy_codes(advance(500 * kMs))) codes.push_back(c);
  }
  EXPECT_TRUE(codes.empty()) << codes.size() << " EMCYs for one occurrence";
  EXPECT_EQ(read(od::kErrorRegister, 0).value & 0x11, 0x11U);
  // SYNC back, fault reset: EMCY 0x0000 and a clean error register.
  cycle(0x0000, 0);
  std::vector<can_frame> out = cycle(0x0080, 0);
  EXPECT_EQ(emcy_codes(out), std::vector<std::uint16_t>{0x0000});
  EXPECT_EQ(read(od::kErrorRegister, 0).value, 0U);
  // A new gap is a new occurrence.
  codes = emcy_codes(advance(5 * kMs));
  EXPECT_EQ(codes, std::vector<std::uint16_t>{0x8100});
}

// ---- stored errors, 0x1003 ----------------------------------------------------------------------

TEST(FakeDriveStoredError, BootsWithTheStoredErrorsAndRefusesNmtStartUntilCleared) {
  DriveSpec c;
  c.node_id = kNode;
  c.stored_errors = {0x5530, 0x3210};  // 0x3210 is the newer one
  Drive sut{c};
  sut.power_on(0);
  std::vector<can_frame> out;
  can_frame f{};
  while (sut.pop_tx(0, f)) out.push_back(f);
  ASSERT_EQ(out.size(), 3U);
  EXPECT_EQ(out[0].can_id, 0x700U + kNode) << "boot-up first";
  co::Emcy e{};
  ASSERT_TRUE(co::decode(out[1], e));
  EXPECT_EQ(e.error_code, 0x5530);
  EXPECT_NE(e.error_register, 0);
  ASSERT_TRUE(co::decode(out[2], e));
  EXPECT_EQ(e.error_code, 0x3210);
  EXPECT_EQ(e.error_register, 0x01 | 0x04) << "generic + voltage";
  EXPECT_TRUE(sut.stored_errors_present());

  const auto sdo = [&](co::SdoKind kind, std::uint16_t index, std::uint8_t sub, std::uint8_t size,
                       std::uint32_t value) {
    can_frame req{};
    co::encode(co::Sdo{kNode, kind, index, sub, size, value}, req);
    sut.on_frame(req, 0);
    co::Sdo r{};
    can_frame g{};
    while (sut.pop_tx(0, g)) {
      if (g.can_id == co::kCobSdoResponseBase + kNode) {
        EXPECT_TRUE(co::decode(g, r));
      }
    }
    return r;
  };
  const auto read = [&](std::uint16_t index, std::uint8_t sub) {
    return sdo(co::SdoKind::kUploadRequest, index, sub, 0, 0).value;
  };
  EXPECT_EQ(read(0x1003, 0), 2U);
  EXPECT_EQ(read(0x1003, 1), 0x3210U) << "newest at sub 1";
  EXPECT_EQ(read(0x1003, 2), 0x5530U);
  EXPECT_EQ(read(od::kErrorRegister, 0), 0x05U);

  can_frame start{};
  co::encode(co::Nmt{co::NmtCommand::kStart, 0}, start);
  sut.on_frame(start, 0);
  EXPECT_EQ(sut.nmt_state(), NmtState::kPreOperational) << "NMT Start refused";
  EXPECT_EQ(sut.counters().nmt_start_refused, 1U);
  // Reset node: still stored, reported again after the boot-up.
  can_frame reset{};
  co::encode(co::Nmt{co::NmtCommand::kResetNode, kNode}, reset);
  sut.on_frame(reset, 0);
  out.clear();
  while (sut.pop_tx(0, f)) out.push_back(f);
  ASSERT_EQ(out.size(), 3U);
  EXPECT_EQ(read(0x1003, 0), 2U);

  EXPECT_EQ(sdo(co::SdoKind::kDownloadRequest, 0x1003, 0, 1, 1).value, 0x06090030U);
  EXPECT_EQ(sdo(co::SdoKind::kDownloadRequest, 0x1003, 1, 4, 0).value, 0x06010002U);
  // Writing 0 clears the history and the stored errors: EMCY 0x0000 after the confirmation.
  can_frame clear{};
  co::encode(co::Sdo{kNode, co::SdoKind::kDownloadRequest, 0x1003, 0, 1, 0}, clear);
  sut.on_frame(clear, 0);
  out.clear();
  while (sut.pop_tx(0, f)) out.push_back(f);
  ASSERT_EQ(out.size(), 2U);
  EXPECT_EQ(out[0].can_id, co::kCobSdoResponseBase + kNode);
  ASSERT_TRUE(co::decode(out[1], e));
  EXPECT_EQ(e.error_code, 0x0000);
  EXPECT_EQ(e.error_register, 0);
  EXPECT_FALSE(sut.stored_errors_present());
  EXPECT_EQ(read(0x1003, 0), 0U);
  // CiA 301: a sub-index past the count has no data.
  const co::Sdo past = sdo(co::SdoKind::kUploadRequest, 0x1003, 1, 0, 0);
  EXPECT_EQ(past.kind, co::SdoKind::kAbortByServer);
  EXPECT_EQ(past.value, co::kSdoAbortNoData);
  EXPECT_EQ(read(od::kErrorRegister, 0), 0U);
  sut.on_frame(start, 0);
  EXPECT_EQ(sut.nmt_state(), NmtState::kOperational);
  // The clear is kept over NMT resets (only a power cycle brings the stored errors back).
  sut.on_frame(reset, 0);
  out.clear();
  while (sut.pop_tx(0, f)) out.push_back(f);
  EXPECT_EQ(out.size(), 1U) << "boot-up only";
  sut.power_on(0);
  EXPECT_TRUE(sut.stored_errors_present());
}

TEST_F(FakeDriveTest, ErrorHistoryHoldsEveryEmcyNewestFirst) {
  EXPECT_EQ(read(0x1003, 0).value, 0U);
  enable_csp();
  sut_.inject(tau::fake::InjectFault{0x2310, false}, now_);
  advance(10 * kMs);
  cycle(0x0000, 0);
  cycle(0x0080, 0);  // EMCY 0x0000 is no error: not in the history
  sut_.inject(tau::fake::InjectFault{0x4310, false}, now_);
  EXPECT_EQ(read(0x1003, 0).value, 2U);
  EXPECT_EQ(read(0x1003, 1).value, 0x4310U);
  EXPECT_EQ(read(0x1003, 2).value, 0x2310U);
  for (int i = 0; i < 10; ++i) sut_.inject(tau::fake::InjectFault{0x5000, false}, now_);
  EXPECT_EQ(read(0x1003, 0).value, 8U) << "8 entries deep";
  drain();
  write_ok(0x1003, 0, 1, 0);
  EXPECT_TRUE(emcy_codes(drain()).empty()) << "no stored error: nothing to reset";
  EXPECT_EQ(read(0x1003, 0).value, 0U);
  EXPECT_EQ(sut_.power_state(), PowerState::kFault) << "the history is not the fault";
}

// ---- objects a DCF writes --------------------------------------------------------------------

TEST_F(FakeDriveTest, DcfObjectsAreStoredWithTheirTypes) {
  struct W {
    std::uint16_t index;
    std::uint8_t sub;
    std::uint8_t size;
    std::uint32_t value;
  };
  for (const W w :
       {W{0x6065, 0, 4, 20000}, W{0x6081, 0, 4, 100000}, W{0x6083, 0, 4, 500000},
        W{0x608F, 1, 4, 4096}, W{0x608F, 2, 4, 1}, W{0x6091, 1, 4, 64}, W{0x6091, 2, 4, 1},
        W{0x6073, 0, 2, 1500}, W{0x6072, 0, 2, 2000},
        W{0x607D, 1, 4, static_cast<std::uint32_t>(-100000)}, W{0x607D, 2, 4, 100000}}) {
    write_ok(w.index, w.sub, w.size, w.value);
    const co::Sdo r = read(w.index, w.sub);
    EXPECT_EQ(r.size, w.size) << std::hex << w.index;
    EXPECT_EQ(r.value, w.value) << std::hex << w.index;
    EXPECT_EQ(write(w.index, w.sub, w.size == 4 ? 2 : 4, w.value).value, 0x06070010U);
  }
  for (const std::uint16_t index :
       {std::uint16_t{0x607D}, std::uint16_t{0x608F}, std::uint16_t{0x6091}}) {
    EXPECT_EQ(read(index, 0).value, 2U);
    EXPECT_EQ(write(index, 0, 1, 2).value, 0x06010002U);
  }
}

TEST_F(FakeDriveTest, SoftwarePositionLimitsStopTheTargetAndSetBit11) {
  enable_csp();
  const std::int32_t p0 = sut_.position_actual_counts();
  nmt(co::NmtCommand::kEnterPreOperational);
  write_ok(0x607D, 1, 4, static_cast<std::uint32_t>(p0 - 1000));
  write_ok(0x607D, 2, 4, static_cast<std::uint32_t>(p0 + 1000));
  nmt(co::NmtCommand::kStart);
  EXPECT_EQ(tpdo1(cycle(0x000F, p0 + 500)).statusword & 0x0800, 0) << "inside";
  EXPECT_NE(tpdo1(cycle(0x000F, p0 + 5000)).statusword & 0x0800, 0) << "outside: bit 11";
  EXPECT_EQ(sut_.latched_target_counts(), p0 + 1000);
  advance(300 * kMs);
  EXPECT_NEAR(sut_.position_actual_counts(), p0 + 1000, 1);
  cycle(0x000F, p0 - 3000);
  EXPECT_EQ(sut_.latched_target_counts(), p0 - 1000);
  cycle(0x000F, p0);
  EXPECT_EQ(tpdo1(cycle(0x000F, p0)).statusword & 0x0800, 0) << "inside again";
}

// ---- real-time properties --------------------------------------------------------------------

TEST_F(FakeDriveTest, CyclicPathDoesNotAllocate) {
  write_ok(od::kProducerHeartbeatTime, 0, 2, 10);
  enable_csp();
  drain();
  can_frame rx{};
  can_frame sy{};
  co::encode(co::Sync{}, sy);
  can_frame out{};
  std::size_t sent = 0;
  std::int32_t target = sut_.position_actual_counts();
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    co::encode(co::Rpdo1{kNode, 0x000F, target += 10}, rx);
    sut_.on_frame(rx, now_);
    now_ += kMs;
    sut_.on_tick(now_);
    sut_.on_frame(sy, now_);
    while (sut_.pop_tx(now_, out)) ++sent;
    tau::fake::TargetRecord rec{};
    while (sut_.pop_target_record(rec)) {
    }
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_GE(sent, 1100U);  // 1000 TPDO1 + 100 TPDO2 + 100 heartbeats
}

}  // namespace
