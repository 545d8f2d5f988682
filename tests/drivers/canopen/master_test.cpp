// Unit tests of the CANopen master + CiA 402 driver against in-process simulated drives
// (tests/support/sim_bus.hpp): configuration checks, start-up by SDO, the enable walk, CSP
// streaming, supervision (EMCY, heartbeat, silence, following error, reset, bus) and no
// allocation. The master's parts have their own tests (sdo_client_test.cpp,
// configurator_test.cpp, supervision_test.cpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "support/alloc_counter.hpp"
#include "support/sim_bus.hpp"
#include "tau/canopen/master.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/canopen/sdo_error.hpp"

namespace {

using namespace tau::canopen;
using tau::test::SimBus;
using tau::test::SimDrive;
using P = tau::cia402::PowerState;
using Kind = SdoError::Kind;
constexpr std::int64_t kMs = 1'000'000;

MasterConfig three_drives() {
  MasterConfig c;
  c.cycle_period_ns = 1'000'000;
  for (std::uint8_t n = 1; n <= 3; ++n) {
    DriveConfig d;
    d.node_id = n;
    c.drives.push_back(d);
  }
  c.boot_timeout_ms = 200;
  c.sdo_timeout_ms = 20;
  return c;
}

std::string what_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

/// What `fn` threw as SdoFailure; a test failure (and nothing) when it threw something else or
/// nothing.
std::optional<SdoError> sdo_error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const SdoFailure& e) {
    return e.error();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an SdoFailure: " << e.what();
    return std::nullopt;
  }
  ADD_FAILURE() << "nothing thrown";
  return std::nullopt;
}

class MasterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    bus_.drives.emplace_back(1, 1000);
    bus_.drives.emplace_back(2, -2000);
    bus_.drives.emplace_back(3, 123456);
  }

  // Runs n cycles of 1 ms with the given targets in counts (empty = hold actual).
  void run(int n, const std::array<std::int32_t, kMaxDrives>* targets = nullptr) {
    for (int i = 0; i < n; ++i) {
      now_ += kMs;
      bus_.tick(now_);
      std::array<std::int32_t, kMaxDrives> t{};
      for (std::size_t k = 0; k < 3; ++k) t[k] = out_.drives[k].position_actual_counts;
      sut_->cycle(rad(targets != nullptr ? *targets : t), now_, out_);
    }
  }

  // Targets in counts -> the radians the master takes (exact round trip through each scale).
  std::array<double, kMaxDrives> rad(const std::array<std::int32_t, kMaxDrives>& counts) const noexcept {
    std::array<double, kMaxDrives> r{};
    for (std::size_t k = 0; k < sut_->drive_count(); ++k) r[k] = to_rad(counts[k], sut_->config().drives[k].scale);
    return r;
  }

  void start(const MasterConfig& c = three_drives()) {
    sut_ = std::make_unique<Master>(c, bus_);
    sut_->start();
  }

  void enable_all() {
    sut_->enable_all();
    for (int i = 0; i < 20 && !out_.all_enabled; ++i) run(1);
    ASSERT_TRUE(out_.all_enabled);
  }

  // Starts with `quick_stop_wait_ms`, enables, and puts drive `i` into Pre-operational from
  // outside: a fault (NMT state), and the drive stays enabled (RPDOs no longer reach it).
  void enabled_then_preoperational(std::size_t i, std::uint16_t quick_stop_wait_ms) {
    MasterConfig c = three_drives();
    c.quick_stop_wait_ms = quick_stop_wait_ms;
    start(c);
    run(60);  // operational heartbeats seen: leaving Operational is a fault now
    enable_all();
    can_frame nmt{};
    encode(Nmt{NmtCommand::kEnterPreOperational, bus_.drives[i].node()}, nmt);
    bus_.send(nmt);
    run(60);
    ASSERT_NE(out_.drives[i].faults & kFaultNmtState, 0U);
    ASSERT_EQ(bus_.drives[i].power(), P::kOperationEnabled);
  }

  std::size_t count_sent(canid_t id) const {
    return static_cast<std::size_t>(std::count_if(bus_.sent.begin(), bus_.sent.end(),
                                                  [&](const can_frame& f) { return f.can_id == id; }));
  }

  SimBus bus_;
  std::unique_ptr<Master> sut_;
  DriveStates out_{};
  std::int64_t now_ = 1'000 * kMs;
};

// ---- configuration -------------------------------------------------------------------------
TEST(MasterConfigCheck, RefusesDuplicateAndInvalidNodes) {
  SimBus bus;
  MasterConfig c = three_drives();
  c.drives[2].node_id = 1;
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("drives[2].node_id 1 is used twice"), std::string::npos);
  c = three_drives();
  c.drives[0].node_id = 0;
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("drives[0].node_id 0"), std::string::npos);
  c = three_drives();
  c.drives[1].node_id = c.master_node_id;
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("master's node-ID"), std::string::npos);
  c = three_drives();
  c.drives.clear();
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("drives: 0 configured"), std::string::npos);
}

TEST(MasterConfigCheck, RefusesACoarseEncoderWithTheFigure) {
  SimBus bus;
  MasterConfig c = three_drives();
  c.drives[1].scale.counts_per_rad = counts_per_rad_from(1 << 20, 1.0);  // no gear: 9 um/count
  const std::string w = what_of([&] { Master m(c, bus); });
  EXPECT_NE(w.find("drives[1].counts_per_rad"), std::string::npos) << w;
  EXPECT_NE(w.find("8.99 um"), std::string::npos) << w;
  c.drives[1].scale.counts_per_rad = counts_per_rad_from(1 << 20, 64.0);
  EXPECT_EQ(what_of([&] { Master m(c, bus); }), "");
}

TEST(MasterConfigCheck, RefusesAnOverloadedBusWithTheFigure) {
  SimBus bus;
  MasterConfig c = three_drives();
  c.bitrate = 500'000;  // 1 kHz on 500 kbit/s: 149 %
  const std::string w = what_of([&] { Master m(c, bus); });
  EXPECT_NE(w.find("bus budget exceeded"), std::string::npos) << w;
  EXPECT_NE(w.find("149.0 %"), std::string::npos) << w;
  c.bitrate = 1'000'000;
  c.drives[0].tpdo2_every_n_syncs = 1;  // 10 frames per cycle: 115 %
  c.drives[1].tpdo2_every_n_syncs = 1;
  c.drives[2].tpdo2_every_n_syncs = 1;
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("115.0 %"), std::string::npos);
  c.cycle_period_ns = 2'000'000;  // 500 Hz: fits
  EXPECT_EQ(what_of([&] { Master m(c, bus); }), "");
}

TEST(MasterConfigCheck, RefusesPeriodsThat0x60C2CannotHold) {
  SimBus bus;
  MasterConfig c = three_drives();
  c.cycle_period_ns = 1'000'500;
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("whole number of microseconds"), std::string::npos);
  c.cycle_period_ns = 1'001'000;  // 1001 us: not value x 10^e with value <= 255
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("0x60C2"), std::string::npos);
  c.sync_counter_overflow = 1;
  c.cycle_period_ns = 4'000'000;
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("sync_counter_overflow"), std::string::npos);
}

TEST(MasterConfigCheck, RefusesTpdoMappingsTheMasterCannotUse) {
  SimBus bus;
  MasterConfig c = three_drives();
  c.drives[0].tpdo1.entries[2] = {0x2000, 0, 32};
  c.drives[0].tpdo1.count = 3;
  std::string w = what_of([&] { Master m(c, bus); });
  EXPECT_NE(w.find("drives[0].tpdo1 entry 2 0x2000:0/32 bits is not an object the master decodes"),
            std::string::npos) << w;
  c = three_drives();
  c.drives[1].tpdo1.entries[1] = {0x606C, 0, 32};  // no position actual
  w = what_of([&] { Master m(c, bus); });
  EXPECT_NE(w.find("drives[1].tpdo1 must carry 0x6041"), std::string::npos) << w;
  c = three_drives();
  c.drives[2].tpdo2.entries[2] = {0x6077, 0, 16};
  c.drives[2].tpdo2.count = 3;  // 80 bits
  w = what_of([&] { Master m(c, bus); });
  EXPECT_NE(w.find("drives[2].tpdo2: 80 bits mapped"), std::string::npos) << w;
  c = three_drives();
  c.drives[2].tpdo1.entries[0] = {0x6041, 0, 32};  // wrong size
  EXPECT_NE(what_of([&] { Master m(c, bus); }).find("0x6041:0/32"), std::string::npos);
}

TEST(MasterConfigCheck, EndpointFiltersCoverOurNodesOnly) {
  const MasterConfig c = three_drives();
  const auto e = Master::endpoint_config(c, "vcan3");
  EXPECT_EQ(e.interface, "vcan3");
  EXPECT_TRUE(e.loopback);
  EXPECT_EQ(e.filters.size(), 15U);
  auto has = [&](canid_t id) {
    return std::any_of(e.filters.begin(), e.filters.end(), [&](const can_filter& f) { return f.can_id == id; });
  };
  for (canid_t id : {0x081U, 0x181U, 0x281U, 0x581U, 0x701U, 0x183U, 0x703U}) EXPECT_TRUE(has(id)) << id;
  EXPECT_FALSE(has(0x184));
  EXPECT_FALSE(has(0x201));  // our own RPDOs are not received
}

TEST(MasterConfigCheck, ValidateNeedsNoChannelAndSaysWhatTheConstructorSays) {
  SimBus bus;
  MasterConfig c = three_drives();
  EXPECT_NO_THROW(validate(c));
  c.drives[2].node_id = 1;
  const std::string free = what_of([&] { validate(c); });
  EXPECT_NE(free.find("drives[2].node_id 1 is used twice"), std::string::npos);
  EXPECT_EQ(free, what_of([&] { Master m(c, bus); }));
  c = three_drives();
  c.drives[0].tpdo2_every_n_syncs = 1;  // TPDO2 every SYNC does not fit at 1 kHz
  EXPECT_THROW(validate(c), std::invalid_argument);
}

TEST(MasterConfigCheck, RefusesPositionLimitsThatAreNotARange) {
  MasterConfig c = three_drives();
  c.drives[1].position_limit_min_counts = 5000;
  c.drives[1].position_limit_max_counts = 5000;
  EXPECT_EQ(what_of([&] { validate(c); }),
            "master config: drives[1].position limits (0x607D): min 5000 must be below max 5000 "
            "counts");
  c.drives[1].position_limit_max_counts = 5001;
  EXPECT_NO_THROW(validate(c));
  c.drives[1].position_limit_min_counts = 0;
  c.drives[1].position_limit_max_counts = 0;
  EXPECT_NO_THROW(validate(c)) << "0 and 0: not written";
}

TEST(MasterConfigCheck, RefusesAnStoBitThatIsNotManufacturerSpecific) {
  MasterConfig c = three_drives();
  for (const int ok : {-1, 8, 14, 15}) {
    c.drives[2].sto_statusword_bit = static_cast<std::int8_t>(ok);
    EXPECT_NO_THROW(validate(c)) << ok;
  }
  c.drives[2].sto_statusword_bit = 4;
  EXPECT_EQ(what_of([&] { validate(c); }),
            "master config: drives[2].sto_statusword_bit 4 is not a manufacturer-specific "
            "statusword bit: give 8, 14 or 15 (the drive's manual), or -1 for none");
}

TEST(DriveStoDetection, VoltageDisabledWhenReadyOrSwitchedOnOrTheVendorBit) {
  DriveState d;
  d.position_valid = true;
  const AxisScale scale{};
  d.statusword = 0x0221;  // Ready to switch on, bit 4 low
  refresh_feedback(d, scale);
  EXPECT_TRUE(d.sto);
  d.statusword = 0x0223;  // Switched on, bit 4 low
  refresh_feedback(d, scale);
  EXPECT_TRUE(d.sto);
  d.statusword = 0x0231;  // Ready to switch on with voltage: no STO
  refresh_feedback(d, scale);
  EXPECT_FALSE(d.sto);
  d.statusword = 0x0240;  // Switch on disabled: bit 4 is low anyway, nothing to tell from it
  refresh_feedback(d, scale);
  EXPECT_FALSE(d.sto);
  d.statusword = 0x8240;  // ... unless the drive's own STO bit says so
  refresh_feedback(d, scale, 15);
  EXPECT_TRUE(d.sto);
  refresh_feedback(d, scale, 14);
  EXPECT_FALSE(d.sto);
  d.position_valid = false;  // no TPDO yet: nothing known
  d.statusword = 0x0221;
  refresh_feedback(d, scale);
  EXPECT_FALSE(d.sto);
}

TEST(MasterConfigCheck, FollowingErrorWindowDefaultsToTheDeployedValue) {
  EXPECT_EQ(DriveConfig{}.following_error_window_counts, 200'000U);
}

// ---- start-up --------------------------------------------------------------------------------
TEST_F(MasterTest, StartResetsAndConfiguresEveryDriveBySdo) {
  MasterConfig c = three_drives();
  for (DriveConfig& d : c.drives) d.following_error_window_counts = 100'000;
  start(c);
  for (const SimDrive& d : bus_.drives) {
    EXPECT_EQ(d.od_value(od::kModesOfOperation, 0), 8U);
    EXPECT_EQ(d.od_value(od::kInterpolationTimePeriod, 1), 1U);
    EXPECT_EQ(d.od_value(od::kInterpolationTimePeriod, 2), 0xFDU);  // -3: 1 x 10^-3 s
    EXPECT_EQ(d.od_value(od::kCommunicationCyclePeriod, 0), 1000U);
    EXPECT_EQ(d.od_value(od::kProducerHeartbeatTime, 0), 50U);
    EXPECT_EQ(d.od_value(od::kConsumerHeartbeatTime, 1), (127U << 16) | 200U);
    EXPECT_EQ(d.od_value(od::kAbortConnectionOption, 0), 1U);
    EXPECT_EQ(d.od_value(od::kFollowingErrorWindow, 0), 100'000U);
    EXPECT_EQ(d.od_value(od::kFollowingErrorTimeout, 0), 10U);
    EXPECT_EQ(d.od_value(od::kTpdo2Communication, 2), 10U);
    // Default mapping written and the PDOs enabled again (bit 31 clear), synchronous.
    const std::uint32_t n = d.node();
    EXPECT_EQ(d.od_value(od::kRpdo1Mapping, 0), 2U);
    EXPECT_EQ(d.od_value(od::kRpdo1Mapping, 1), 0x60400010U);
    EXPECT_EQ(d.od_value(od::kRpdo1Mapping, 2), 0x607A0020U);
    EXPECT_EQ(d.od_value(od::kRpdo1Communication, 1), 0x200U + n);
    EXPECT_EQ(d.od_value(od::kRpdo1Communication, 2), 1U);
    EXPECT_EQ(d.od_value(od::kTpdo1Mapping, 1), 0x60410010U);
    EXPECT_EQ(d.od_value(od::kTpdo1Mapping, 2), 0x60640020U);
    EXPECT_EQ(d.od_value(od::kTpdo1Communication, 1), 0x40000180U + n);  // bit 30: no RTR
    EXPECT_EQ(d.od_value(od::kTpdo1Communication, 2), 1U);
    EXPECT_EQ(d.od_value(od::kTpdo2Mapping, 1), 0x606C0020U);
    EXPECT_EQ(d.od_value(od::kTpdo2Mapping, 2), 0x60F40020U);
    EXPECT_EQ(d.od_value(od::kTpdo2Communication, 1), 0x40000280U + n);
    EXPECT_EQ(d.nmt(), NmtState::kPreOperational);  // NMT start comes with the first cycle
  }
  EXPECT_EQ(count_sent(0x000), 6U);  // reset communication + enter pre-operational, no start yet
  EXPECT_EQ(count_sent(0x080), 0U);
  run(1);
  for (const SimDrive& d : bus_.drives) EXPECT_EQ(d.nmt(), NmtState::kOperational);
  // NMT start precedes the first SYNC.
  const auto start_it = std::find_if(bus_.sent.begin(), bus_.sent.end(), [](const can_frame& f) {
    return f.can_id == 0x000 && f.data[0] == 0x01;
  });
  const auto sync_it = std::find_if(bus_.sent.begin(), bus_.sent.end(), [](const can_frame& f) { return f.can_id == 0x080; });
  ASSERT_NE(start_it, bus_.sent.end());
  EXPECT_LT(start_it, sync_it);
  EXPECT_EQ(count_sent(0x77F), 1U);  // master heartbeat
}

TEST_F(MasterTest, ConfiguredTpdoMappingsAreWrittenAndDecoded) {
  MasterConfig c = three_drives();
  for (DriveConfig& d : c.drives) {
    d.tpdo1.entries[2] = {0x6061, 0, 8};  // statusword + position + mode display: 7 bytes
    d.tpdo1.count = 3;
    d.tpdo2 = TpdoMapping{};
    d.tpdo2.entries[0] = {0x6077, 0, 16};
    d.tpdo2.entries[1] = {0x606C, 0, 32};
    d.tpdo2.entries[2] = {0x603F, 0, 16};
    d.tpdo2.count = 3;
    d.tpdo2_every_n_syncs = 2;
  }
  start(c);
  EXPECT_EQ(sut_->budget_input().tpdo1_bytes, 7U);
  EXPECT_EQ(sut_->budget_input().tpdo2_bytes, 8U);
  const SimDrive& d = bus_.drives[1];
  EXPECT_EQ(d.od_value(od::kTpdo1Mapping, 0), 3U);
  EXPECT_EQ(d.od_value(od::kTpdo1Mapping, 3), 0x60610008U);
  EXPECT_EQ(d.od_value(od::kTpdo2Mapping, 1), 0x60770010U);
  EXPECT_EQ(d.od_value(od::kTpdo2Mapping, 3), 0x603F0010U);
  run(4);
  EXPECT_EQ(out_.bus.malformed_frames, 0U);
  EXPECT_EQ(out_.drives[1].position_actual_counts, -2000);
  EXPECT_EQ(out_.drives[1].mode_display, 8);
  EXPECT_TRUE(out_.drives[1].tpdo2_valid);
  EXPECT_EQ(out_.drives[1].torque_actual_permille, -321);
  EXPECT_EQ(out_.drives[1].velocity_actual_counts_per_s, 1234);
  EXPECT_EQ(out_.drives[1].error_code, 0x2310);
  enable_all();
}

// A drive whose fixed RPDO mapping is target first, controlword second, torque offset last.
TEST_F(MasterTest, AConfiguredRpdoMappingIsWrittenAndSentInItsOrder) {
  MasterConfig c = three_drives();
  for (DriveConfig& d : c.drives) {
    d.rpdo1 = PdoMapping{};
    d.rpdo1.entries[0] = {od::kTargetPosition, 0, 32};
    d.rpdo1.entries[1] = {od::kControlword, 0, 16};
    d.rpdo1.entries[2] = {od::kTorqueOffset, 0, 16};
    d.rpdo1.count = 3;
  }
  start(c);
  EXPECT_EQ(sut_->budget_input().rpdo_bytes, 8U);
  const SimDrive& d = bus_.drives[2];
  EXPECT_EQ(d.od_value(od::kRpdo1Mapping, 0), 3U);
  EXPECT_EQ(d.od_value(od::kRpdo1Mapping, 1), 0x607A0020U);
  EXPECT_EQ(d.od_value(od::kRpdo1Mapping, 2), 0x60400010U);
  EXPECT_EQ(d.od_value(od::kRpdo1Mapping, 3), 0x60B20010U);
  enable_all();  // the drive decodes the controlword from byte 4: it enables
  const std::array<std::int32_t, kMaxDrives> targets{1500, -1500, 123556};
  run(30, &targets);
  for (const SimDrive& sd : bus_.drives) {
    EXPECT_EQ(sd.rpdo_length_errors, 0U);
    EXPECT_EQ(sd.last_rpdo_other(), 0U) << "the torque offset is sent as 0";
  }
  EXPECT_EQ(bus_.drives[2].position(), 123556);
  EXPECT_EQ(bus_.drives[0].position(), 1500);
}

TEST(MasterConfigCheck, RefusesRpdoMappingsTheMasterCannotFill) {
  MasterConfig c = three_drives();
  c.drives[0].rpdo1 = PdoMapping{};
  c.drives[0].rpdo1.entries[0] = {od::kTargetPosition, 0, 32};
  c.drives[0].rpdo1.count = 1;
  EXPECT_NE(what_of([&] { validate(c); }).find("rpdo1 must carry 0x6040 (controlword) and 0x607A"),
            std::string::npos);
  c.drives[0].rpdo1.entries[1] = {0x6071, 0, 16};  // target torque: not sent by the master
  c.drives[0].rpdo1.count = 2;
  EXPECT_NE(what_of([&] { validate(c); }).find("0x6071:0/16 bits is not an object the master sends"),
            std::string::npos);
}

// The drive's own parameters: after the identity checks, before the master's objects, in order.
TEST_F(MasterTest, ParameterWritesGoOutAfterTheChecksInTheirOrder) {
  MasterConfig c = three_drives();
  c.drives[1].parameters = {{0x6081, 0, 4, 100000, "t.toml:3"},
                            {0x608F, 1, 4, 4096, "t.toml:4"},
                            {0x6073, 0, 2, 1500, "t.toml:5"}};
  start(c);
  const SimDrive& d = bus_.drives[1];
  EXPECT_EQ(d.od_value(0x6081, 0), 100000U);
  EXPECT_EQ(d.od_value(0x608F, 1), 4096U);
  EXPECT_EQ(d.od_value(0x6073, 0), 1500U);
  std::vector<std::pair<std::uint16_t, std::uint8_t>> downloads;
  std::size_t last_read = 0;
  for (std::size_t k = 0; k < d.sdo_log.size(); ++k) {
    const auto& [download, index, sub] = d.sdo_log[k];
    if (download) downloads.emplace_back(index, sub);
    if (!download && index == od::kSupportedDriveModes) last_read = k;
  }
  // After the checks the power stage goes down (quick stop, statusword, disable voltage,
  // statusword), then the drive's parameters, then the master's objects.
  ASSERT_GE(downloads.size(), 6U);
  EXPECT_EQ(downloads[0], std::make_pair(od::kControlword, std::uint8_t{0}));
  EXPECT_EQ(downloads[1], std::make_pair(od::kControlword, std::uint8_t{0}));
  EXPECT_EQ(downloads[2], std::make_pair(std::uint16_t{0x6081}, std::uint8_t{0}));
  EXPECT_EQ(downloads[3], std::make_pair(std::uint16_t{0x608F}, std::uint8_t{1}));
  EXPECT_EQ(downloads[4], std::make_pair(std::uint16_t{0x6073}, std::uint8_t{0}));
  EXPECT_EQ(downloads[5], std::make_pair(od::kModesOfOperation, std::uint8_t{0}));
  ASSERT_GT(d.sdo_log.size(), last_read + 5);
  EXPECT_TRUE(std::get<0>(d.sdo_log[last_read + 1])) << "the first write follows the 0x6502 check";
  EXPECT_EQ(std::get<1>(d.sdo_log[last_read + 1]), od::kControlword);
  EXPECT_EQ(d.sdo_log[last_read + 2], std::make_tuple(false, od::kStatusword, std::uint8_t{0}));
  EXPECT_EQ(d.sdo_log[last_read + 4], std::make_tuple(false, od::kStatusword, std::uint8_t{0}));
  EXPECT_EQ(d.sdo_log[last_read + 5], std::make_tuple(true, std::uint16_t{0x6081}, std::uint8_t{0}));
  EXPECT_EQ(d.od_value(od::kControlword, 0), 0U) << "disable voltage last";
}

TEST(MasterConfigCheck, RefusesParameterWritesThatCollideOrDoNotFit) {
  MasterConfig c = three_drives();
  c.drives[2].parameters = {{0x6065, 0, 4, 1000, "t.toml:9"}};
  EXPECT_NE(what_of([&] { validate(c); })
                .find("t.toml:9: 0x6065:0 is written by the master itself (from its own settings)"),
            std::string::npos);
  c.drives[2].parameters = {{0x1A00, 1, 4, 0x60410010, "t.toml:10"}};
  EXPECT_NE(what_of([&] { validate(c); }).find("t.toml:10: 0x1A00:1 is a PDO object"),
            std::string::npos);
  c.drives[2].parameters = {{0x6073, 0, 2, 70000, "t.toml:11"}};
  EXPECT_NE(what_of([&] { validate(c); }).find("t.toml:11: 0x6073:0 = 70000 does not fit in 2 bytes"),
            std::string::npos);
  c.drives[2].parameters.assign(kMaxParameterWrites + 1, ParameterWrite{0x6081, 0, 4, 1, ""});
  EXPECT_NE(what_of([&] { validate(c); }).find("parameter writes, at most 64"), std::string::npos);
}

TEST_F(MasterTest, StartNamesTheAbortedObjectAndItsCode) {
  bus_.drives[1].abort_index = od::kInterpolationTimePeriod;
  bus_.drives[1].abort_code = kSdoAbortValueTooHigh;
  sut_ = std::make_unique<Master>(three_drives(), bus_);
  EXPECT_EQ(sdo_error_of([&] { sut_->start(); }), (SdoError{.node = 2,
                                                          .index = od::kInterpolationTimePeriod,
                                                          .subindex = 1,
                                                          .read = false,
                                                          .kind = Kind::kAbort,
                                                          .abort_code = kSdoAbortValueTooHigh}));
}

// The one line a user sees for a refused configuration (the SDO client's text, composed in
// sdo_client_test.cpp, with the start-up's frame around it).
TEST_F(MasterTest, AFailedStartSaysWhatFailedInOneLine) {
  bus_.drives[1].abort_index = od::kInterpolationTimePeriod;
  bus_.drives[1].abort_code = kSdoAbortValueTooHigh;
  sut_ = std::make_unique<Master>(three_drives(), bus_);
  EXPECT_EQ(what_of([&] { sut_->start(); }),
            "CANopen start-up: drive node 2: SDO write 0x60C2:01 = 1 aborted with 0x06090031 (value "
            "of parameter written too high (download only)) (configuration refused)");
}

TEST_F(MasterTest, StartRefusesAModeReadBackOtherThanCsp) {
  bus_.drives[2].mode_display_override = 1;
  sut_ = std::make_unique<Master>(three_drives(), bus_);
  EXPECT_EQ(sdo_error_of([&] { sut_->start(); }), (SdoError{.node = 3,
                                                          .index = od::kModesOfOperationDisplay,
                                                          .subindex = 0,
                                                          .read = true,
                                                          .kind = Kind::kReadBack,
                                                          .value = 1,
                                                          .expected = 8,
                                                          .mask = 0xFFFFFFFFU}));
}

// Issue 12: the master checks what it talks to (CiA 302-2 boot-up) before writing anything.
TEST_F(MasterTest, StartRefusesANodeThatIsNotACia402DriveBeforeWritingToIt) {
  bus_.drives[1].device_type = 0;  // a CiA 301 device, no profile
  sut_ = std::make_unique<Master>(three_drives(), bus_);
  EXPECT_EQ(sdo_error_of([&] { sut_->start(); }), (SdoError{.node = 2,
                                                          .index = od::kDeviceType,
                                                          .subindex = 0,
                                                          .read = true,
                                                          .kind = Kind::kReadBack,
                                                          .value = 0,
                                                          .expected = 402,
                                                          .mask = 0xFFFF}));
  for (const auto& [download, index, sub] : bus_.drives[1].sdo_log) {
    EXPECT_FALSE(download) << "wrote " << std::hex << index << ":" << int(sub)
                           << " to a node that is not a CiA 402 drive";
  }
}

TEST_F(MasterTest, StartChecksTheConfiguredIdentity) {
  MasterConfig c = three_drives();
  c.drives[2].vendor_id = 0x00000A1D;  // right
  c.drives[2].product_code = 0x00000999;  // wrong
  sut_ = std::make_unique<Master>(c, bus_);
  EXPECT_EQ(sdo_error_of([&] { sut_->start(); }), (SdoError{.node = 3,
                                                          .index = od::kIdentity,
                                                          .subindex = 2,
                                                          .read = true,
                                                          .kind = Kind::kReadBack,
                                                          .value = 0x402,
                                                          .expected = 0x999,
                                                          .mask = 0xFFFFFFFFU}));
}

TEST_F(MasterTest, StartRefusesADriveWithoutCyclicSynchronousPosition) {
  bus_.drives[0].supported_modes = 0x01;  // profile position only
  sut_ = std::make_unique<Master>(three_drives(), bus_);
  EXPECT_EQ(sdo_error_of([&] { sut_->start(); }), (SdoError{.node = 1,
                                                          .index = od::kSupportedDriveModes,
                                                          .subindex = 0,
                                                          .read = true,
                                                          .kind = Kind::kReadBack,
                                                          .value = 0x01,
                                                          .expected = 1U << 7,
                                                          .mask = 1U << 7}));
}

// CiA 301 allows an expedited upload without the size: the object's size says which bytes count.
TEST_F(MasterTest, AnUploadWithoutTheSizeIsReadByTheObjectsSize) {
  for (SimDrive& d : bus_.drives) d.upload_without_size = true;
  start(three_drives());
  for (const SimDrive& d : bus_.drives) EXPECT_EQ(d.od_value(od::kModesOfOperation, 0), 8U);
}

// A request that timed out is aborted before it is sent again: the server never sees two
// copies of one transfer.
TEST_F(MasterTest, ATimedOutSdoRequestIsAbortedBeforeTheRetry) {
  bus_.drives[0].drop_sdo_requests = 1;
  start(three_drives());
  std::vector<std::uint8_t> commands;  // command bytes of node 1's SDO requests, in order
  for (const can_frame& f : bus_.sent) {
    if (f.can_id == 0x601) commands.push_back(f.data[0]);
  }
  ASSERT_GE(commands.size(), 3U);
  EXPECT_EQ(commands[0], 0x40);  // upload 0x1000 (dropped)
  EXPECT_EQ(commands[1], 0x80);  // abort it
  EXPECT_EQ(commands[2], 0x40);  // then the retry
}

// Issue 12: after a controlled stop the drives must not fault when the master goes quiet.
TEST_F(MasterTest, ReleaseHandsTheDrivesBackWithoutTheirSupervisionOfTheMaster) {
  start(three_drives());
  enable_all();
  run(10);
  sut_->disable_all();
  run(20);
  sut_->release();
  for (const SimDrive& d : bus_.drives) {
    EXPECT_EQ(d.nmt(), NmtState::kPreOperational) << "node " << int(d.node());
    EXPECT_EQ(d.od_value(od::kConsumerHeartbeatTime, 1), 0U) << "node " << int(d.node());
    EXPECT_EQ(d.od_value(od::kCommunicationCyclePeriod, 0), 0U) << "node " << int(d.node());
  }
  // A drive that does not answer is named; the others are still released.
  bus_.drives[1].drop_sdo_requests = 1000;
  bus_.drives[0].sdo_log.clear();
  const std::string w = what_of([&] { sut_->release(); });
  EXPECT_NE(w.find("drive node 2"), std::string::npos) << w;
  EXPECT_FALSE(bus_.drives[0].sdo_log.empty());
  EXPECT_FALSE(bus_.drives[2].sdo_log.empty());
}

TEST_F(MasterTest, ReleaseDisablesADriveTheCycleDidNotDisable) {
  start(three_drives());
  enable_all();
  run(5);
  sut_->release();  // no disable request first: the drives are still enabled
  for (const SimDrive& d : bus_.drives) {
    EXPECT_EQ(d.power(), P::kSwitchOnDisabled) << "node " << int(d.node());
    EXPECT_EQ(d.nmt(), NmtState::kPreOperational) << "node " << int(d.node());
  }
}

// ---- errors stored in a drive at start-up (0x1001, 0x1003) ----------------------------------
TEST_F(MasterTest, StoredErrorsAtStartUpAreReportedAndClearedWhenTheConfigurationAllows) {
  bus_.drives[0].error_register = 0x11;  // generic + communication
  bus_.drives[0].error_history = {0x8130, 0x00018210};
  bus_.drives[2].error_history = {0x2310};  // history only: the error is gone
  MasterConfig c = three_drives();
  c.clear_stored_errors = true;
  start(c);
  const auto& info = sut_->device_info(0);
  EXPECT_EQ(info.error_register, 0x11);
  EXPECT_EQ(info.stored_errors, (std::vector<std::uint32_t>{0x8130, 0x00018210}));
  EXPECT_TRUE(info.errors_cleared);
  EXPECT_EQ(bus_.drives[0].error_register, 0);
  EXPECT_TRUE(bus_.drives[0].error_history.empty());
  // A drive whose register is clear keeps its history: reported, not cleared.
  EXPECT_EQ(sut_->device_info(2).stored_errors, (std::vector<std::uint32_t>{0x2310}));
  EXPECT_FALSE(sut_->device_info(2).errors_cleared);
  EXPECT_EQ(bus_.drives[2].error_history.size(), 1U);
  EXPECT_TRUE(sut_->device_info(1).stored_errors.empty());
  // The boot-up EMCY was the stored error, reported above: no fault at cycle 0, and the drive
  // takes NMT start and enables.
  run(1);
  EXPECT_EQ(out_.drives[0].faults & kFaultEmcy, 0U);
  enable_all();
  EXPECT_EQ(bus_.drives[0].nmt(), NmtState::kOperational);
  EXPECT_EQ(out_.drives[0].faults, 0U);
}

// 0x1003 shrank between the read of its count and of its entries (CiA 301: no data past the
// count): the entries read are reported and the start goes on.
TEST_F(MasterTest, AnErrorHistoryThatShrinksWhileReadIsReportedAsFarAsItWasRead) {
  bus_.drives[2].error_history = {0x2310};
  bus_.drives[2].error_count_extra = 2;  // sub0 says 3
  start(three_drives());
  EXPECT_EQ(sut_->device_info(2).stored_errors, (std::vector<std::uint32_t>{0x2310}));
  const auto& log = bus_.drives[2].sdo_log;
  EXPECT_EQ(std::count(log.begin(), log.end(), std::make_tuple(false, od::kPreDefinedErrorField,
                                                               std::uint8_t{2})),
            1) << "sub 2 was asked once, sub 3 not after its abort";
  EXPECT_EQ(std::count(log.begin(), log.end(), std::make_tuple(false, od::kPreDefinedErrorField,
                                                               std::uint8_t{3})),
            0);
  enable_all();
  EXPECT_EQ(bus_.drives[2].nmt(), NmtState::kOperational);
}

TEST_F(MasterTest, AStoredErrorIsRefusedNamingItWhenTheConfigurationDoesNotClear) {
  bus_.drives[1].error_register = 0x11;
  bus_.drives[1].error_history = {0x8130, 0x00018210};
  const std::string w = what_of([&] { start(three_drives()); });
  EXPECT_NE(w.find("drive node 2 has error register 0x1001 = 0x11 at start-up (stored errors, "
                   "newest first: 0x8130, 0x8210 (info 0x0001))"),
            std::string::npos)
      << w;
  EXPECT_NE(w.find("clear_stored_errors = true"), std::string::npos) << w;
  for (const auto& [download, index, sub] : bus_.drives[1].sdo_log) {
    EXPECT_FALSE(download && index == od::kPreDefinedErrorField) << "0x1003 written";
  }
  EXPECT_EQ(bus_.drives[1].error_register, 0x11);
}

TEST_F(MasterTest, AnErrorStillPresentAfterClearingIsRefused) {
  bus_.drives[0].error_register = 0x01;
  bus_.drives[0].error_history = {0x5530};
  bus_.drives[0].error_persists = true;
  MasterConfig c = three_drives();
  c.clear_stored_errors = true;
  const std::string w = what_of([&] { start(c); });
  EXPECT_NE(w.find("after clearing 0x1003 the error register is still 0x01"), std::string::npos) << w;
  // Without a history object there is nothing to clear: refused too.
  bus_.drives[0].error_persists = false;
  bus_.drives[0].has_error_history = false;
  const std::string w2 = what_of([&] { start(c); });
  EXPECT_NE(w2.find("none in 0x1003"), std::string::npos) << w2;
  EXPECT_NE(w2.find("no error history (0x1003) to clear"), std::string::npos) << w2;
}

// A drive in CiA 402 Fault at start-up (e.g. its heartbeat consumer saw a crashed master) sets
// 0x1001 for that present fault: reported, not refused as a stored error, nothing cleared.
TEST_F(MasterTest, ADriveInFaultAtStartUpIsNotRefusedAsAStoredError) {
  std::vector<can_frame> emcy;
  bus_.drives[1].fault(0x8130, emcy);  // heartbeat lost
  bus_.drives[1].error_register = 0x11;
  start(three_drives());  // clear_stored_errors = false: a stored error would be refused
  const auto& info = sut_->device_info(1);
  EXPECT_TRUE(info.in_fault);
  EXPECT_EQ(info.error_register, 0x11);
  EXPECT_FALSE(info.errors_cleared);
  EXPECT_FALSE(sut_->device_info(0).in_fault);
  for (const auto& [download, index, sub] : bus_.drives[1].sdo_log) {
    EXPECT_FALSE(download && index == od::kPreDefinedErrorField) << "0x1003 written";
  }
  EXPECT_EQ(bus_.drives[1].power(), P::kFault);
}

TEST_F(MasterTest, StartReadsTheDeviceNameBySegmentedUpload) {
  bus_.drives[0].device_name = "TAU sim servo, a name longer than one segment";
  start(three_drives());
  EXPECT_EQ(sut_->device_info(0).name, "TAU sim servo, a name longer than one segment");
  EXPECT_EQ(sut_->device_info(1).name, "");  // no 0x1008 on that drive: not an error
  EXPECT_EQ(sut_->device_info(0).software, "");
  // The frames: initiate (0x40), then segment requests with alternating toggles.
  std::vector<std::uint8_t> commands;
  for (const can_frame& f : bus_.sent) {
    if (f.can_id == 0x601 && (f.data[0] == 0x60 || f.data[0] == 0x70)) commands.push_back(f.data[0]);
  }
  ASSERT_EQ(commands.size(), 7U);  // 45 bytes: 7 segments
  for (std::size_t i = 0; i < commands.size(); ++i) {
    EXPECT_EQ(commands[i], i % 2 == 0 ? 0x60 : 0x70) << "segment " << i;
  }
}

TEST_F(MasterTest, ALongWriteGoesBySegmentedDownload) {
  start(three_drives());
  const std::string text = "arm 2, left cell, serial 4711-B";  // 31 bytes: 5 segments
  sut_->sdo_write_bytes(1, 0x2002, 0, text);
  EXPECT_EQ(bus_.drives[1].downloaded.at({0x2002, 0}), text);
  EXPECT_EQ(bus_.drives[1].download_announced(), text.size());
  // The frames: initiate 0x21 with the size, then segments with alternating toggles, the last
  // with c = 1 and n = 7 - 3 unused bytes.
  std::vector<std::uint8_t> commands;
  for (const can_frame& f : bus_.sent) {
    if (f.can_id == 0x602 && ((f.data[0] >> 5) == 0 || f.data[0] == 0x21)) commands.push_back(f.data[0]);
  }
  ASSERT_EQ(commands.size(), 6U);
  EXPECT_EQ(commands[0], 0x21);
  EXPECT_EQ(commands[1], 0x00);
  EXPECT_EQ(commands[2], 0x10);
  EXPECT_EQ(commands[3], 0x00);
  EXPECT_EQ(commands[4], 0x10);
  EXPECT_EQ(commands[5], 0x00 | (4 << 1) | 0x01);  // 3 data bytes, last
  // Four bytes or fewer go expedited.
  sut_->sdo_write_bytes(1, 0x2003, 0, "abc");
  EXPECT_EQ(bus_.drives[1].od_value(0x2003, 0), 0x636261U);
  // A server answering with the wrong toggle: aborted 0x05030000 by the master and named.
  bus_.drives[1].bad_download_toggle = true;
  EXPECT_EQ(sdo_error_of([&] { sut_->sdo_write_bytes(1, 0x2002, 0, text); }),
            (SdoError{.node = 2,
                      .index = 0x2002,
                      .subindex = 0,
                      .read = false,
                      .kind = Kind::kProtocol,
                      .abort_code = kSdoAbortToggle}));
  EXPECT_NE(what_of([&] { sut_->sdo_write_bytes(1, 0x2002, 0, ""); }).find("1 .. 256 bytes"),
            std::string::npos);
}

TEST_F(MasterTest, ASegmentWithTheWrongToggleIsAborted) {
  bus_.drives[1].device_name = "a name that needs three segments";
  bus_.drives[1].bad_toggle = true;
  start(three_drives());
  EXPECT_EQ(sut_->device_info(1).name.rfind("? (", 0), 0U) << sut_->device_info(1).name;
  EXPECT_NE(sut_->device_info(1).name.find("0x05030000"), std::string::npos)
      << sut_->device_info(1).name;
  bool aborted = false;
  for (const can_frame& f : bus_.sent) {
    aborted = aborted || (f.can_id == 0x602 && f.data[0] == 0x80 && f.data[4] == 0x00 &&
                          f.data[7] == 0x05 && f.data[6] == 0x03);
  }
  EXPECT_TRUE(aborted) << "no abort 0x05030000 sent";
}

TEST_F(MasterTest, StartNamesDrivesWithoutBootUp) {
  bus_.drives[1].answers = false;
  sut_ = std::make_unique<Master>(three_drives(), bus_);
  const std::string w = what_of([&] { sut_->start(); });
  EXPECT_NE(w.find("no boot-up from drive node(s) 2 within 200 ms"), std::string::npos) << w;
}

TEST_F(MasterTest, SdoReadAndWriteOffTheCycle) {
  start();
  sut_->sdo_write(0, 0x2000, 3, 0xCAFE, 2);
  EXPECT_EQ(bus_.drives[0].od_value(0x2000, 3), 0xCAFEU);
  EXPECT_EQ(sut_->sdo_read(0, 0x2000, 3), 0xCAFEU);
  EXPECT_EQ(sdo_error_of([&] { sut_->sdo_read(2, 0x2345, 0); }),
            (SdoError{.node = 3,
                      .index = 0x2345,
                      .subindex = 0,
                      .read = true,
                      .kind = Kind::kAbort,
                      .abort_code = kSdoAbortNoObject}));
  bus_.drives[0].answers = false;
  EXPECT_EQ(sdo_error_of([&] { sut_->sdo_read(0, 0x2000, 3); }),
            (SdoError{.node = 1,
                      .index = 0x2000,
                      .subindex = 3,
                      .read = true,
                      .kind = Kind::kTimeout,
                      .abort_code = kSdoAbortTimeout}));
}

// ---- CiA 402 ---------------------------------------------------------------------------------
TEST_F(MasterTest, EnableWalksShutdownSwitchOnEnableWithoutAJump) {
  start();
  run(2);
  EXPECT_EQ(out_.drives[0].power, P::kSwitchOnDisabled);
  EXPECT_FALSE(out_.any_fault);
  enable_all();
  for (const SimDrive& d : bus_.drives) {
    // Every controlword the drive latched, with repeats collapsed.
    std::vector<std::uint16_t> seq;
    for (std::uint16_t cw : d.controlwords()) {
      if (seq.empty() || seq.back() != cw) seq.push_back(cw);
    }
    // Disabled = Shutdown (Ready to switch on); enable adds Switch on, then Enable operation.
    EXPECT_EQ(seq, (std::vector<std::uint16_t>{0x0006, 0x0007, 0x000F})) << int(d.node());
    // The target never differed from the actual position while enabling.
    for (std::int32_t t : d.targets()) EXPECT_EQ(t, d.position());
  }
  EXPECT_EQ(out_.drives[2].position_actual_counts, 123456);
  EXPECT_TRUE(out_.drives[2].following_target);
  EXPECT_EQ(out_.drives[2].power, P::kOperationEnabled);
}

TEST_F(MasterTest, CspStreamsTheTargetEveryCycle) {
  start();
  run(1);
  enable_all();
  std::array<std::int32_t, kMaxDrives> t{1000, -2000, 123456};
  for (int k = 1; k <= 50; ++k) {
    t[0] += 100;
    t[1] -= 50;
    t[2] += 7;
    run(1, &t);
    EXPECT_EQ(out_.drives[0].target_sent_counts, t[0]);
    EXPECT_EQ(out_.drives[0].controlword_sent, 0x000F);
  }
  run(2, &t);  // one cycle latency: the drive has latched the last target by now
  EXPECT_EQ(bus_.drives[0].position(), 1000 + 5000);
  EXPECT_EQ(bus_.drives[1].position(), -2000 - 2500);
  EXPECT_EQ(out_.drives[2].position_actual_counts, 123456 + 350);
  EXPECT_NEAR(out_.drives[0].position_rad, 6000 / DriveConfig{}.scale.counts_per_rad, 1e-12);
  EXPECT_FALSE(out_.any_fault);
}

TEST_F(MasterTest, SplitReceiveSendReportsFreshnessPerReceive) {
  start();
  run(2);
  EXPECT_TRUE(out_.drives[0].tpdo1_fresh);
  sut_->receive(now_ += kMs);  // the answer to the last cycle's SYNC
  sut_->snapshot(out_);
  EXPECT_TRUE(out_.drives[0].tpdo1_fresh);
  sut_->receive(now_ += kMs);  // nothing new since
  sut_->snapshot(out_);
  EXPECT_FALSE(out_.drives[0].tpdo1_fresh);
  EXPECT_TRUE(out_.drives[0].position_valid);
  std::array<std::int32_t, kMaxDrives> t{1000, -2000, 123456};
  sut_->send(rad(t), now_);  // SYNC: the drives answer
  sut_->receive(now_ += kMs);
  sut_->snapshot(out_);
  EXPECT_TRUE(out_.drives[0].tpdo1_fresh);
  EXPECT_TRUE(out_.drives[2].tpdo1_fresh);
}

TEST_F(MasterTest, StepLimitClampsATargetJump) {
  MasterConfig c = three_drives();
  c.max_target_step_counts = 500;
  start(c);
  run(1);
  enable_all();
  std::array<std::int32_t, kMaxDrives> t{1000 + 2000, -2000, 123456};
  run(1, &t);
  EXPECT_EQ(out_.drives[0].target_sent_counts, 1500);
  EXPECT_TRUE(out_.drives[0].target_limited);
  run(1, &t);
  EXPECT_EQ(out_.drives[0].target_sent_counts, 2000);
  EXPECT_FALSE(out_.drives[1].target_limited);
}

TEST_F(MasterTest, DriveFaultIsReportedAndResetOnARisingEdge) {
  start();
  run(1);
  enable_all();
  bus_.drives[1].fault(0x2310, bus_.rx());
  run(2);
  const DriveState& d = out_.drives[1];
  EXPECT_NE(d.faults & kFaultDrive, 0U);
  EXPECT_NE(d.faults & kFaultEmcy, 0U);
  EXPECT_EQ(d.last_emcy_code, 0x2310);
  EXPECT_EQ(emcy_code_text(d.last_emcy_code), "continuous over-current");
  EXPECT_EQ(d.power, P::kFault);
  EXPECT_TRUE(out_.any_fault);
  // A fault on one drive stops all of them.
  EXPECT_EQ(out_.drives[0].request, Request::kQuickStop);
  run(3);
  EXPECT_EQ(bus_.drives[0].power(), P::kQuickStopActive);
  char text[128];
  describe_faults(d.faults, text, sizeof text);
  EXPECT_STREQ(text, "drive fault, EMCY");

  const std::size_t before = bus_.drives[1].controlwords().size();
  sut_->fault_reset_all();
  run(4);
  const auto& cws = bus_.drives[1].controlwords();
  std::vector<std::uint16_t> after(cws.begin() + static_cast<std::ptrdiff_t>(before), cws.end());
  ASSERT_GE(after.size(), 3U);
  EXPECT_EQ(after[0] & 0x80, 0) << "bit 7 low first";
  EXPECT_EQ(after[1], 0x0080) << "then the rising edge";
  EXPECT_EQ(bus_.drives[1].power(), P::kSwitchOnDisabled);
  EXPECT_EQ(out_.drives[1].faults & kFaultDrive, 0U);
  enable_all();  // re-enable, seeded again
  EXPECT_FALSE(out_.any_fault);
  for (const SimDrive& sd : bus_.drives) EXPECT_EQ(sd.power(), P::kOperationEnabled);
}

TEST_F(MasterTest, TheMastersQuickStopHoldsAgainstARepeatedEnableWhileFaultsAreLatched) {
  start();
  run(1);
  enable_all();
  bus_.drives[1].fault(0x2310, bus_.rx());
  // The loop keeps asking for enable every cycle, as CanopenDriveBus forwards it.
  for (int i = 0; i < 5; ++i) {
    sut_->enable_all();
    run(1);
  }
  EXPECT_EQ(out_.drives[0].request, Request::kQuickStop);
  EXPECT_EQ(out_.drives[2].request, Request::kQuickStop);
  EXPECT_EQ(bus_.drives[0].power(), P::kQuickStopActive);
  EXPECT_EQ(bus_.drives[2].power(), P::kQuickStopActive);
  // Another request ends the hold (the loop reacts to the fault by asking for disable) ...
  sut_->request(2, Request::kDisable);
  run(1);
  EXPECT_EQ(out_.drives[2].request, Request::kDisable);
  // ... and so does a fault reset that clears every fault.
  sut_->fault_reset_all();
  for (int i = 0; i < 40 && !out_.all_enabled; ++i) {
    sut_->enable_all();
    run(1);
  }
  EXPECT_FALSE(out_.any_fault);
  EXPECT_TRUE(out_.all_enabled);
}

TEST_F(MasterTest, QuickStopRequestSendsQuickStop) {
  start();
  run(1);
  enable_all();
  sut_->request(2, Request::kQuickStop);
  run(1);
  EXPECT_EQ(out_.drives[2].controlword_sent, 0x0002);
  run(2);
  EXPECT_EQ(bus_.drives[2].power(), P::kQuickStopActive);
  EXPECT_EQ(bus_.drives[0].power(), P::kOperationEnabled);
  sut_->request(2, Request::kDisable);
  run(3);
  EXPECT_EQ(out_.drives[2].power, P::kReadyToSwitchOn);
}

// ---- supervision ------------------------------------------------------------------------------
TEST_F(MasterTest, HeartbeatLossIsDetectedWithinTheConsumerTime) {
  start();
  run(1);
  enable_all();
  bus_.drives[0].heartbeat_on = false;
  const std::int64_t stopped = now_;
  std::int64_t detected = 0;
  for (int i = 0; i < 400 && detected == 0; ++i) {
    run(1);
    if ((out_.drives[0].faults & kFaultHeartbeat) != 0) detected = now_;
  }
  ASSERT_NE(detected, 0);
  // Last heartbeat was at most 50 ms before `stopped`; the timeout is 150 ms after it.
  EXPECT_LE(detected - stopped, 151 * kMs);
  EXPECT_GE(detected - stopped, 100 * kMs);
  EXPECT_EQ(out_.drives[1].faults, 0U);
  bus_.drives[0].heartbeat_on = true;
  run(60);
  EXPECT_EQ(out_.drives[0].active_faults & kFaultHeartbeat, 0U);
  sut_->fault_reset(0);
  run(1);
  EXPECT_EQ(out_.drives[0].faults, 0U);
}

TEST_F(MasterTest, TpdoSilenceIsDetectedAfterTheConfiguredCycles) {
  start();
  run(1);
  enable_all();
  bus_.drives[2].silent_pdo = true;
  run(3);  // the first of these cycles still reads the answer to the last SYNC before silence
  EXPECT_EQ(out_.drives[2].faults & kFaultSilent, 0U);
  EXPECT_EQ(out_.drives[2].tpdo1_missed_cycles, 2U);
  run(1);
  EXPECT_NE(out_.drives[2].faults & kFaultSilent, 0U);
  EXPECT_EQ(out_.drives[2].tpdo1_missed_cycles, 3U);
}

// Issue 28 item 1: a silence found while the RPDOs go out (in send()) quick-stops the drives only
// after all of them: none gets Quick stop in that cycle, and the user's request of the next
// cycle (the loop's category 0 stop, Disable voltage) is the next controlword of every drive.
TEST_F(MasterTest, ASilenceFoundWhileSendingQuickStopsNoDriveBeforeTheNextRequest) {
  start();
  run(1);
  enable_all();
  std::array<std::size_t, 3> before{};
  for (std::size_t k = 0; k < 3; ++k) before[k] = bus_.drives[k].controlwords().size();
  bus_.drives[1].silent_pdo = true;
  for (int i = 0; i < 10 && (out_.drives[1].faults & kFaultSilent) == 0; ++i) run(1);
  ASSERT_NE(out_.drives[1].faults & kFaultSilent, 0U);
  EXPECT_EQ(out_.drives[2].request, Request::kQuickStop);  // the master's own reaction, after
  sut_->request_all(Request::kDisableVoltage);
  run(2);
  for (const std::size_t k : {std::size_t{0}, std::size_t{2}}) {
    const auto& cws = bus_.drives[k].controlwords();
    std::optional<std::uint16_t> first_other;
    for (std::size_t i = before[k]; i < cws.size() && !first_other; ++i) {
      if (cws[i] != 0x000F) first_other = cws[i];
    }
    ASSERT_TRUE(first_other.has_value()) << "drive " << k;
    EXPECT_EQ(*first_other, 0x0000) << "drive " << k << ": Disable voltage, no quick stop first";
  }
}

// Issue 24: the reset runs until the answer to a SYNC sent after it has been checked, so a
// drive that answers again right at the reset is cleared by that one reset; one still silent
// stays latched.
TEST_F(MasterTest, OneResetClearsADriveThatAnswersAgainRightAtTheReset) {
  start();
  run(1);
  enable_all();
  bus_.drives[2].silent_pdo = true;
  run(6);
  ASSERT_NE(out_.drives[2].faults & kFaultSilent, 0U);
  bus_.drives[2].silent_pdo = false;
  sut_->fault_reset_all();  // no cycle between: the master has not seen it answer yet
  run(1);
  EXPECT_NE(out_.drives[2].faults & kFaultSilent, 0U);  // its first answer is still due
  run(1);
  EXPECT_EQ(out_.drives[2].faults, 0U) << out_.drives[2].faults;
  EXPECT_EQ(out_.drives[2].tpdo1_missed_cycles, 0U);

  bus_.drives[2].silent_pdo = true;
  run(6);
  ASSERT_NE(out_.drives[2].faults & kFaultSilent, 0U);
  sut_->fault_reset_all();  // the cause is still there
  run(10);
  EXPECT_NE(out_.drives[2].faults & kFaultSilent, 0U);
  EXPECT_FALSE(out_.drives[2].resetting);  // the reset has ended: the cell gets its answer

  // Behind a busy host the drive answers again only after the reset: within the SYNCs that
  // made it silent (tpdo_timeout_cycles = 3 here) the same reset still clears it.
  sut_->fault_reset_all();
  run(1);
  EXPECT_TRUE(out_.drives[2].resetting);
  bus_.drives[2].silent_pdo = false;
  run(2);
  EXPECT_EQ(out_.drives[2].faults, 0U) << out_.drives[2].faults;
  run(1);
  EXPECT_FALSE(out_.drives[2].resetting);
}

TEST_F(MasterTest, FollowingErrorBitAndIgnoredTargetAreFaults) {
  start();
  run(1);
  enable_all();
  bus_.drives[0].extra_status_bits = tau::cia402::kSwFollowingError;
  run(2);
  EXPECT_NE(out_.drives[0].faults & kFaultFollowingError, 0U);
  EXPECT_TRUE(out_.drives[0].following_error);
  sut_->fault_reset_all();
  bus_.drives[0].extra_status_bits = 0;
  run(2);
  enable_all();
  bus_.drives[1].ignore_target = true;
  run(25);
  EXPECT_NE(out_.drives[1].faults & kFaultNotFollowing, 0U);
  EXPECT_FALSE(out_.drives[1].following_target);
}

TEST_F(MasterTest, RebootedDriveIsReportedAndReconfigured) {
  start();
  run(1);
  enable_all();
  bus_.drives[1].reboot(bus_.rx());
  run(1);
  EXPECT_NE(out_.drives[1].faults & kFaultRemoteReset, 0U);
  EXPECT_EQ(out_.drives[1].boot_ups, 2U);
  EXPECT_TRUE(out_.drives[1].reconfiguring);
  for (int i = 0; i < 40 && !out_.drives[1].configured; ++i) run(1);
  ASSERT_TRUE(out_.drives[1].configured);
  EXPECT_EQ(bus_.drives[1].od_value(od::kModesOfOperation, 0), 8U);
  EXPECT_EQ(bus_.drives[1].nmt(), NmtState::kOperational);
  EXPECT_EQ(bus_.drives[1].nmt_starts(), 2U);
  run(2);
  sut_->fault_reset_all();
  enable_all();
  EXPECT_FALSE(out_.any_fault);
}

// Found by tools/fault-campaign (a reboot overlapping a full TX queue): the drive rebooted, its
// boot-up never reached the bus, and with its heartbeat producer back at 0 it said nothing at all
// in Pre-operational. Every fault reset was refused ("still present") and nothing configured it.
TEST_F(MasterTest, ADriveThatRebootedUnseenIsConfiguredAgainByTheFaultReset) {
  start();
  run(1);
  enable_all();
  std::vector<can_frame> lost;
  bus_.drives[1].reboot(lost);  // its boot-up is lost
  for (int i = 0; i < 400 && (out_.drives[1].faults & kFaultHeartbeat) == 0; ++i) run(1);
  ASSERT_NE(out_.drives[1].faults & kFaultHeartbeat, 0U);
  EXPECT_NE(out_.drives[1].faults & kFaultSilent, 0U);
  EXPECT_EQ(out_.drives[1].boot_ups, 1U);  // the master never saw it reboot
  EXPECT_EQ(bus_.drives[1].nmt(), NmtState::kPreOperational);
  sut_->fault_reset_all();
  for (int i = 0; i < 80 && (out_.drives[1].reconfiguring || out_.drives[1].faults != 0); ++i) run(1);
  EXPECT_EQ(out_.drives[1].faults, 0U);
  EXPECT_TRUE(out_.drives[1].configured);
  EXPECT_EQ(bus_.drives[1].nmt(), NmtState::kOperational);
  EXPECT_EQ(bus_.drives[1].nmt_starts(), 2U);
  EXPECT_EQ(bus_.drives[1].od_value(od::kModesOfOperation, 0), 8U);
  enable_all();
  EXPECT_FALSE(out_.any_fault);
}

TEST_F(MasterTest, DriveLeavingOperationalIsAFaultAndFaultResetRestartsIt) {
  start();
  run(1);  // NMT start sent
  can_frame hb{};
  encode(Heartbeat{1, NmtState::kPreOperational}, hb);
  bus_.inject(hb);  // sent before the drive processed the NMT start: not a fault
  run(1);
  EXPECT_EQ(out_.drives[0].faults & kFaultNmtState, 0U);
  run(60);  // operational heartbeats by now
  EXPECT_EQ(out_.drives[0].nmt, NmtState::kOperational);
  enable_all();
  can_frame nmt{};
  encode(Nmt{NmtCommand::kEnterPreOperational, 1}, nmt);
  bus_.send(nmt);  // someone puts drive 1 into Pre-operational
  run(60);
  EXPECT_NE(out_.drives[0].faults & kFaultNmtState, 0U);
  EXPECT_NE(out_.drives[0].faults & kFaultSilent, 0U);  // no PDOs outside Operational
  EXPECT_EQ(out_.drives[2].request, Request::kQuickStop);
  // Drive 1 never saw the quick stop: RPDOs do not reach a Pre-operational drive. It is still
  // enabled, and refuses 0x60C2 so (campaign seed 12: every reset's reconfiguration refused).
  EXPECT_EQ(bus_.drives[0].power(), P::kOperationEnabled);
  bus_.drives[0].sdo_log.clear();
  sut_->fault_reset_all();  // reconfigures drive 1 and starts it again
  for (int i = 0; i < 60 && (out_.drives[0].reconfiguring || out_.drives[0].faults != 0); ++i) run(1);
  EXPECT_EQ(out_.drives[0].faults, 0U);
  EXPECT_EQ(bus_.drives[0].nmt(), NmtState::kOperational);
  EXPECT_EQ(bus_.drives[0].nmt_starts(), 2U);
  // The reconfiguration brought it down by SDO before it wrote the drive's objects.
  EXPECT_NE(bus_.drives[0].power(), P::kOperationEnabled);
  const auto& log = bus_.drives[0].sdo_log;
  const auto first = [&](std::uint16_t index) {
    return std::find_if(log.begin(), log.end(), [&](const auto& e) { return std::get<1>(e) == index; });
  };
  ASSERT_NE(first(od::kInterpolationTimePeriod), log.end());
  EXPECT_LT(first(od::kControlword), first(od::kInterpolationTimePeriod));
  enable_all();
}

TEST_F(MasterTest, AQuickStopThatHoldsIsEndedByDisableVoltageBeforeTheConfiguration) {
  bus_.drives[1].quick_stop_holds = true;  // 0x605A 5..7: Quick stop active until told
  enabled_then_preoperational(1, 30);
  sut_->fault_reset_all();
  int cycles = 0;
  for (; cycles < 200 && (out_.drives[1].reconfiguring || out_.drives[1].faults != 0); ++cycles) run(1);
  EXPECT_EQ(out_.drives[1].faults, 0U);
  EXPECT_GE(cycles, 30) << "it waited the quick-stop time first";
  EXPECT_EQ(bus_.drives[1].nmt(), NmtState::kOperational);
  enable_all();
}

TEST_F(MasterTest, ADriveThatStaysEnabledFailsItsConfigurationNamingTheStatusword) {
  bus_.drives[2].quick_stop_holds = true;
  bus_.drives[2].ignore_sdo_controlword = true;
  enabled_then_preoperational(2, 20);
  sut_->fault_reset_all();
  run(1);
  ASSERT_TRUE(out_.drives[2].reconfiguring);
  for (int i = 0; i < 200 && out_.drives[2].reconfiguring; ++i) run(1);
  EXPECT_FALSE(out_.drives[2].reconfiguring);
  EXPECT_NE(out_.drives[2].faults & kFaultConfig, 0U);
  EXPECT_EQ(out_.drives[2].last_sdo_index, od::kStatusword);
  EXPECT_EQ(bus_.drives[2].nmt(), NmtState::kPreOperational) << "not started while enabled";
  EXPECT_EQ(bus_.drives[2].od_value(od::kInterpolationTimePeriod, 1), 1U) << "written at start-up only";
}

TEST_F(MasterTest, MalformedAndForeignFramesAreCountedAndIgnored) {
  start();
  run(1);
  enable_all();
  const std::int32_t pos = out_.drives[0].position_actual_counts;
  can_frame f{};
  f.can_id = 0x181;
  f.len = 5;  // TPDO1 must be 6 bytes
  f.data[0] = 0x08;
  bus_.inject(f);
  f.can_id = 0x701;
  f.len = 2;  // heartbeat must be 1 byte
  bus_.inject(f);
  f.can_id = 0x081;
  f.len = 3;  // EMCY must be 8
  bus_.inject(f);
  f.can_id = 0x185;  // node 5 is not ours
  f.len = 6;
  bus_.inject(f);
  f.can_id = 0x7E5;  // LSS
  bus_.inject(f);
  run(1);
  EXPECT_EQ(out_.bus.malformed_frames, 3U);
  EXPECT_EQ(out_.drives[0].malformed_frames, 3U);
  EXPECT_EQ(out_.bus.foreign_frames, 2U);
  EXPECT_EQ(out_.drives[0].position_actual_counts, pos);
  EXPECT_FALSE(out_.any_fault);
  EXPECT_TRUE(out_.all_enabled);
}

TEST_F(MasterTest, BusOffAndRepeatedTxDropsRaiseABusFault) {
  start();
  run(1);
  enable_all();
  bus_.drop_tx = true;
  run(1);  // 3 RPDOs + SYNC dropped: threshold 3 reached
  bus_.drop_tx = false;
  EXPECT_TRUE(out_.bus.fault);
  EXPECT_GE(out_.bus.tx_dropped, 3U);
  EXPECT_NE(out_.drives[1].faults & kFaultBus, 0U);
  run(1);
  sut_->fault_reset_all();
  run(1);
  EXPECT_FALSE(out_.bus.fault);

  can_frame e{};
  e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  e.len = CAN_ERR_DLC;
  bus_.inject(e);
  run(1);
  EXPECT_EQ(out_.bus.controller, tau::can::ControllerState::kBusOff);
  EXPECT_TRUE(out_.bus.fault);
  EXPECT_EQ(out_.bus.error_frames, 1U);
  sut_->fault_reset_all();
  EXPECT_TRUE(out_.bus.fault) << "still bus-off: the fault stays";
  e.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
  bus_.inject(e);
  run(1);
  EXPECT_TRUE(out_.bus.restarted);
  EXPECT_EQ(out_.bus.controller, tau::can::ControllerState::kErrorActive);
  sut_->fault_reset_all();
  run(1);
  EXPECT_FALSE(out_.bus.fault);
}

TEST_F(MasterTest, BusCountsAreTheChannels) {
  start();
  run(1);
  enable_all();
  bus_.drop_tx = true;
  run(1);
  bus_.drop_tx = false;
  run(1);
  EXPECT_EQ(out_.bus.tx_dropped, bus_.stats().tx_dropped);
  EXPECT_EQ(out_.bus.tx_frames, bus_.stats().tx_frames);
  EXPECT_EQ(out_.bus.tx_consecutive_drops, 0U);
  EXPECT_EQ(out_.bus.controller, bus_.controller_state());
}

TEST_F(MasterTest, SyncCounterRunsFromOneToTheOverflowValue) {
  MasterConfig c = three_drives();
  c.sync_counter_overflow = 4;
  start(c);
  EXPECT_EQ(bus_.drives[0].od_value(od::kSyncCounterOverflow, 0), 4U);
  run(9);
  std::vector<int> counters;
  for (const can_frame& f : bus_.sent) {
    if (f.can_id == 0x080) {
      ASSERT_EQ(f.len, 1);
      counters.push_back(f.data[0]);
    }
  }
  EXPECT_EQ(counters, (std::vector<int>{1, 2, 3, 4, 1, 2, 3, 4, 1}));
}

TEST_F(MasterTest, CycleDoesNotAllocate) {
  start();
  run(1);
  enable_all();
  bus_.record = false;
  for (SimDrive& d : bus_.drives) d.log = false;
  std::array<std::int32_t, kMaxDrives> t{1000, -2000, 123456};
  tau::test::AllocationCounter counter;
  for (int i = 0; i < 2000; ++i) {
    now_ += kMs;
    bus_.tick(now_);
    t[0] += 3;
    sut_->cycle(rad(t), now_, out_);
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(out_.all_enabled);
  EXPECT_EQ(out_.drives[0].target_sent_counts, t[0]);
}

// ---- bus budget and units ------------------------------------------------------------------
TEST(BusBudget, FrameBitsMatchCanframelen) {
  EXPECT_EQ(frame_bits_worst_case(0), 55U);
  EXPECT_EQ(frame_bits_worst_case(1), 65U);
  EXPECT_EQ(frame_bits_worst_case(6), 115U);
  EXPECT_EQ(frame_bits_worst_case(8), 135U);
  EXPECT_EQ(frame_bits_no_stuffing(0), 47U);
  EXPECT_EQ(frame_bits_no_stuffing(6), 95U);
  EXPECT_EQ(frame_bits_no_stuffing(8), 111U);
}

TEST(BusBudget, MinimalSetAt1kHzFitsAt62To75Percent) {
  const BusBudget b = compute_bus_budget(BusBudgetInput{});
  EXPECT_DOUBLE_EQ(b.critical_bits_worst, 745.0);
  EXPECT_DOUBLE_EQ(b.critical_bits_no_stuffing, 617.0);
  EXPECT_DOUBLE_EQ(b.load_worst_percent, 74.5);
  EXPECT_DOUBLE_EQ(b.load_no_stuffing_percent, 61.7);
  EXPECT_TRUE(b.fits());
}

TEST(BusBudget, TpdoTwoEveryCycleDoesNotFitAt1kHz) {
  BusBudgetInput in;
  in.tpdo2_every_n_syncs = 1;
  const BusBudget b = compute_bus_budget(in);
  EXPECT_DOUBLE_EQ(b.mean_bits_worst, 1150.0);
  EXPECT_FALSE(b.fits());
  EXPECT_THROW(check_bus_budget(in), std::invalid_argument);
  in.tpdo2_every_n_syncs = 10;
  const BusBudget ten = check_bus_budget(in);
  EXPECT_NEAR(ten.load_worst_percent, 74.5 + 40.5 / 10, 1e-9);
  EXPECT_DOUBLE_EQ(ten.peak_load_worst_percent, 115.0);
  in.cycle_hz = 500;
  in.tpdo2_every_n_syncs = 1;
  EXPECT_NEAR(check_bus_budget(in).load_worst_percent, 57.5, 1e-9);
}

TEST(BusBudget, HeartbeatsAndCounterAreIncluded) {
  BusBudgetInput in;
  in.drive_heartbeat_ms = 100;
  in.master_heartbeat_ms = 100;
  in.sync_counter = true;
  const BusBudget b = compute_bus_budget(in);
  // SYNC with counter 65 instead of 55; 4 heartbeats per 100 ms = 0.04 frames per 1 ms cycle.
  EXPECT_NEAR(b.mean_bits_worst, 755.0 + 0.04 * 65.0, 1e-9);
  EXPECT_THROW(check_bus_budget(BusBudgetInput{0}), std::invalid_argument);
}

TEST(Units, CountsAndRadiansRoundTrip) {
  AxisScale s;
  s.counts_per_rad = counts_per_rad_from(1 << 20, 64.0);
  s.zero_offset_counts = -5000;
  EXPECT_NEAR(s.counts_per_rad, 10680707.43, 0.01);
  EXPECT_EQ(to_counts(0.0, s), -5000);
  EXPECT_EQ(to_counts(1.0, s), -5000 + 10680707);
  EXPECT_EQ(to_counts(-1.0, s), -5000 - 10680707);
  for (double th : {-3.1, -0.5, 1e-7, 0.25, 3.1}) {
    EXPECT_NEAR(to_rad(to_counts(th, s), s), th, 0.5 / s.counts_per_rad);
  }
  EXPECT_NEAR(tcp_per_count_m(s.counts_per_rad, 1.35) * 1e6, 0.1264, 1e-4);
  EXPECT_NEAR(tcp_per_count_m(counts_per_rad_from(1 << 20, 1.0), 1.35) * 1e6, 8.09, 0.01);
  EXPECT_EQ(to_counts(1e6, s), INT32_MAX);
  EXPECT_EQ(to_counts(-1e6, s), INT32_MIN);
  EXPECT_NEAR(to_rad_per_s(10680707, s), 1.0, 1e-7);
}

}  // namespace
