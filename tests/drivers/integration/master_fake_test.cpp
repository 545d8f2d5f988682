// The CANopen master against the fake CiA 402 drives on a real vcan interface (through
// tools/vcan-run): start-up and SDO configuration, the enable walk, CSP tracking, every
// injected fault detected and reported, fault reset and re-enable, malformed and foreign
// frames, a drive dropping out and coming back, no allocation per cycle on the real socket, and
// a candump capture compared with what the master meant to send.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <numbers>
#include <functional>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "support/alloc_counter.hpp"
#include "tau/can/socketcan.hpp"
#include "tau/canopen/master.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/fake/drive.hpp"
#include "support/vcan_rig.hpp"
#include "tau/fake/runner.hpp"
#include "tau/service/config.hpp"

namespace {

using namespace tau::canopen;
using P = tau::cia402::PowerState;
constexpr std::int64_t kMs = 1'000'000;
// 20 ms: generous for User-Mode Linux (one virtual CPU for master, fakes and candump) on a
// shared machine; the fakes' SYNC timeout is 1.5 periods.
constexpr std::int64_t kPeriodNs = 20 * kMs;
constexpr std::int32_t kStartCounts = 250'000;

std::string iface() { return tau::test::vcan_interface(); }
std::int64_t now_ns() { return tau::test::monotonic_now_ns(); }
void sleep_until(std::int64_t t_ns) { tau::test::sleep_until_ns(t_ns); }

MasterConfig master_config() {
  MasterConfig c;
  c.cycle_period_ns = kPeriodNs;
  for (std::uint8_t n = 1; n <= 3; ++n) {
    DriveConfig d;
    d.node_id = n;
    d.heartbeat_producer_ms = 50;
    d.heartbeat_timeout_ms = 400;
    d.following_error_window_counts = 100'000;
    d.following_error_timeout_ms = 20;
    d.tpdo2_every_n_syncs = 5;
    c.drives.push_back(d);
  }
  c.master_heartbeat_ms = 50;
  c.drive_consumer_timeout_ms = 1000;
  // The host running User-Mode Linux is shared: pauses of tens of ms happen. The drives'
  // SYNC supervision (1.5 periods) would turn those into faults, so it is off here; heartbeat
  // times are generous for the same reason. Timing is measured in the benchmark, not here.
  c.drive_sync_supervision = false;
  c.sdo_timeout_ms = 300;
  c.boot_timeout_ms = 3000;
  c.tpdo_timeout_cycles = 4;
  return c;
}

tau::fake::RunnerOptions fake_options() {
  tau::fake::RunnerOptions o;
  o.drive.initial_position_counts = kStartCounts;
  return o;
}

std::string why(const DriveStates& s);

/// Channel that records every frame the master sends (for the candump comparison).
class RecordingChannel final : public Channel {
 public:
  explicit RecordingChannel(const tau::can::EndpointConfig& c) : inner_(c) { sent.reserve(1 << 16); }
  tau::can::TxStatus send(const can_frame& f) noexcept override {
    const auto s = inner_.send(f);
    if (s == tau::can::TxStatus::kSent && sent.size() < sent.capacity()) sent.push_back(f);
    return s;
  }
  tau::can::RxStatus receive(tau::can::RxFrame& out) noexcept override { return inner_.receive(out); }
  bool wait_readable(int ms) noexcept override { return inner_.wait_readable(ms); }
  const tau::can::EndpointStats& stats() const noexcept override { return inner_.stats(); }
  tau::can::ControllerState controller_state() const noexcept override { return inner_.controller_state(); }
  std::vector<can_frame> sent;

 private:
  EndpointChannel inner_;
};

/// Three fake drives and the master on one vcan interface, cycled from the test thread.
class Rig {
 public:
  explicit Rig(MasterConfig config = master_config(), tau::fake::RunnerOptions options = fake_options())
      : config_(std::move(config)),
        fake_(iface(), {1, 2, 3}, std::move(options)),
        channel_(Master::endpoint_config(config_, iface())),
        master_(config_, channel_) {
    fake_.start();
  }
  ~Rig() { fake_.stop(); }

  Master& master() { return master_; }
  tau::fake::DriveRunner& fake() { return fake_; }
  RecordingChannel& channel() { return channel_; }
  const DriveStates& out() const { return out_; }
  std::array<std::int32_t, kMaxDrives> targets{};
  /// Called before each cycle; may change `targets`. Default: hold the actual positions.
  std::function<void(std::uint64_t)> plan;

  /// `targets` [counts] -> the radians the master takes (exact round trip through each scale).
  std::array<double, kMaxDrives> target_rad() const noexcept {
    std::array<double, kMaxDrives> r{};
    for (std::size_t i = 0; i < config_.drives.size(); ++i) r[i] = to_rad(targets[i], config_.drives[i].scale);
    return r;
  }

  void start() {
    master_.start();
    next_ = now_ns();
  }

  void cycle() {
    next_ += kPeriodNs;
    const std::int64_t now = now_ns();
    if (next_ < now) next_ = now;  // re-phase after a pause
    sleep_until(next_);
    if (plan) {
      plan(out_.cycle);
    } else {
      for (std::size_t i = 0; i < 3; ++i) {
        if (!out_.drives[i].operation_enabled) targets[i] = out_.drives[i].position_actual_counts;
      }
    }
    master_.cycle(target_rad(), now_ns(), out_);
  }

  /// Cycles until `done` or `max_cycles`; returns whether `done` became true.
  bool run_until(const std::function<bool(const DriveStates&)>& done, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i) {
      cycle();
      if (done(out_)) return true;
    }
    return false;
  }
  void run(int cycles) {
    for (int i = 0; i < cycles; ++i) cycle();
  }

  ::testing::AssertionResult enable() {
    master_.enable_all();
    if (run_until([](const DriveStates& s) { return s.all_enabled; }, 100)) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "not all drives enabled: " << why(out_);
  }

 private:
  MasterConfig config_;
  tau::fake::DriveRunner fake_;
  RecordingChannel channel_;
  Master master_;
  DriveStates out_{};
  std::int64_t next_ = 0;
};

std::string faults_text(std::uint32_t f) {
  char b[160];
  describe_faults(f, b, sizeof b);
  return b;
}

/// Why a drive is not where a test wants it, for failure messages.
std::string why(const DriveStates& s) {
  std::string out;
  for (std::size_t i = 0; i < s.count; ++i) {
    const DriveState& d = s.drives[i];
    char b[200];
    std::snprintf(b, sizeof b, "[node %u: %s, sw 0x%04X, faults {%s}, EMCY 0x%04X x%u] ", d.node_id,
                  std::string(tau::cia402::to_string(d.power)).c_str(), d.statusword, faults_text(d.faults).c_str(),
                  d.last_emcy_code, d.emcy_count);
    out += b;
  }
  return out;
}

// ---- start-up ------------------------------------------------------------------------------
TEST(MasterOnVcan, StartUpConfiguresEveryDriveBySdo) {
  Rig rig;
  rig.start();  // the fakes booted before the master existed: reset communication finds them
  for (std::size_t i = 0; i < 3; ++i) {
    Master& m = rig.master();
    EXPECT_EQ(m.sdo_read(i, od::kDeviceType, 0), od::kDeviceTypeCia402Servo);
    EXPECT_EQ(m.sdo_read(i, od::kModesOfOperation, 0), 8U);
    EXPECT_EQ(m.sdo_read(i, od::kModesOfOperationDisplay, 0), 8U);
    EXPECT_EQ(m.sdo_read(i, od::kInterpolationTimePeriod, 1), 20U);
    EXPECT_EQ(m.sdo_read(i, od::kInterpolationTimePeriod, 2), 0xFDU);
    EXPECT_EQ(m.sdo_read(i, od::kCommunicationCyclePeriod, 0), 0U);  // supervision off, see above
    EXPECT_EQ(m.sdo_read(i, od::kProducerHeartbeatTime, 0), 50U);
    EXPECT_EQ(m.sdo_read(i, od::kConsumerHeartbeatTime, 1), (127U << 16) | 1000U);
    EXPECT_EQ(m.sdo_read(i, od::kAbortConnectionOption, 0), 1U);
    EXPECT_EQ(m.sdo_read(i, od::kFollowingErrorWindow, 0), 100'000U);
    EXPECT_EQ(m.sdo_read(i, od::kFollowingErrorTimeout, 0), 20U);
    EXPECT_EQ(m.sdo_read(i, od::kTpdo2Communication, 2), 5U);
    EXPECT_EQ(m.sdo_read(i, od::kTpdo1Communication, 1), 0x40000181U + i);  // enabled, no RTR
    EXPECT_EQ(m.sdo_read(i, od::kTpdo1Mapping, 0), 2U);
    EXPECT_EQ(m.sdo_read(i, od::kRpdo1Mapping, 2), 0x607A0020U);
    EXPECT_EQ(m.sdo_read(i, od::kRpdo1Communication, 2), 1U);
    const auto snap = rig.fake().snapshot(static_cast<std::uint8_t>(i + 1));
    EXPECT_EQ(snap.nmt, NmtState::kPreOperational);
  }
  // Unknown objects abort with the proper code, which the master reports.
  try {
    rig.master().sdo_read(0, 0x2345, 0);
    ADD_FAILURE() << "reading a missing object must throw";
  } catch (const SdoFailure& e) {
    EXPECT_EQ(e.error(), (SdoError{.node = 1,
                                   .index = 0x2345,
                                   .subindex = 0,
                                   .read = true,
                                   .kind = SdoError::Kind::kAbort,
                                   .abort_code = kSdoAbortNoObject}))
        << e.what();
  }
  rig.run(3);
  for (std::uint8_t n = 1; n <= 3; ++n) EXPECT_EQ(rig.fake().snapshot(n).nmt, NmtState::kOperational);
  rig.run(12);
  for (const DriveState& d : rig.out().drives) {
    EXPECT_TRUE(d.configured);
    EXPECT_TRUE(d.heartbeat_seen);
    EXPECT_EQ(d.nmt, NmtState::kOperational);
    EXPECT_EQ(d.position_actual_counts, kStartCounts);
    EXPECT_TRUE(d.tpdo2_valid);
    EXPECT_EQ(d.faults, 0U) << faults_text(d.faults) << " EMCY " << std::hex << d.last_emcy_code;
  }
}

// Issue 12: the master checks what it talks to before writing to it, and reads the device
// name (a segmented upload: it is longer than 4 bytes).
TEST(MasterOnVcan, StartUpRefusesAnotherProductBeforeWritingToIt) {
  MasterConfig c = master_config();
  c.drives[1].vendor_id = 0x00000A1D;
  c.drives[1].product_code = 0x00000999;  // the fake reports 0x402
  Rig rig(c);
  try {
    rig.master().start();
    ADD_FAILURE() << "start() must refuse node 2";
  } catch (const std::runtime_error& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("drive node 2: SDO read 0x1018:02: read back 0x00000402, expected 0x00000999 "
                     "(product code)"),
              std::string::npos)
        << w;
  }
  // What went to node 2: reads (0x40) only, 0x1000, then 0x1018:1, 0x1018:2, no download
  // (a request that timed out on the loaded guest is aborted and sent again: counted once).
  std::vector<std::pair<std::uint16_t, std::uint8_t>> reads;
  for (const can_frame& f : rig.channel().sent) {
    if (f.can_id != 0x602) continue;
    EXPECT_NE(f.data[0] & 0xE0, 0x20) << "a download to a node whose identity is wrong";
    if (f.data[0] != 0x40) continue;
    const std::pair<std::uint16_t, std::uint8_t> object{
        static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8)), f.data[3]};
    if (reads.empty() || reads.back() != object) reads.push_back(object);  // a retry: once
  }
  ASSERT_GE(reads.size(), 3U);
  EXPECT_EQ(reads[0], std::make_pair(od::kDeviceType, std::uint8_t{0}));
  EXPECT_EQ(reads[1], std::make_pair(od::kIdentity, std::uint8_t{1}));
  EXPECT_EQ(reads[2], std::make_pair(od::kIdentity, std::uint8_t{2}));
}

// Issue 12: a drive configured from its DCF (the fake drive's EDS with ParameterValues, read
// through the controller's configuration): the SDO downloads on the bus, captured by another
// socket, are the file's values in the file's order, right after the identity checks and
// before the master's own objects.
TEST(MasterOnVcan, ADcfDrivenStartUpWritesTheFilesParametersInItsOrder) {
  std::ifstream in(TAU_FAKE_DRIVE_EDS);
  ASSERT_TRUE(in) << TAU_FAKE_DRIVE_EDS;
  std::string dcf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto set = [&](const std::string& section, const std::string& value) {
    const std::size_t at = dcf.find("\n[" + section + "]\n");
    ASSERT_NE(at, std::string::npos) << section;
    dcf.insert(at + section.size() + 4, "ParameterValue=" + value + "\n");
  };
  // Written in the order of the ParameterValue lines (the sections' order in the file).
  set("6073", "1800");
  set("607Dsub1", "-900000");
  set("607Dsub2", "900000");
  set("6081", "150000");
  set("6083", "2500000");
  dcf += "\n[DeviceComissioning]\nNodeID=2\nBaudrate=1000\n";
  const std::string path = "/tmp/tau-master-vcan-" + std::to_string(::getpid()) + ".dcf";
  std::ofstream(path) << dcf;
  // position_limit_margin_deg < 0: the DCF's own 0x607D values are written, not the master's.
  const tau::service::ServiceConfig service = tau::service::parse_config(
      "[drives]\nposition_limit_margin_deg = -1\n[drives.2]\ndcf = \"" + path +
          "\"\n[drives.2.sdo]\n0x6072 = 900\n",
      "cell.toml");
  std::remove(path.c_str());
  MasterConfig c = master_config();
  c.drives[1].parameters = service.master.drives[1].parameters;
  c.drives[1].vendor_id = 0x00000A1D;  // the fake's: 0x1018:1 is checked too
  ASSERT_EQ(c.drives[1].parameters.size(), 6U);

  // The capture: every frame on the bus, from a socket of its own (loopback shows it ours).
  tau::can::EndpointConfig capture_config;
  capture_config.interface = iface();
  capture_config.error_mask = 0;
  capture_config.receive_buffer_bytes = 1 << 20;
  tau::can::Endpoint capture(capture_config);
  Rig rig(c);
  rig.start();
  std::vector<std::pair<std::uint16_t, std::uint8_t>> downloads;  // to node 2, retries once
  std::vector<std::uint32_t> values;
  std::set<std::pair<std::uint16_t, std::uint8_t>> checks_before;  // reads before the first download
  tau::can::RxFrame rx{};
  while (capture.receive(rx) == tau::can::RxStatus::kData) {
    const can_frame& f = rx.frame;
    if (f.can_id != 0x602) continue;
    const std::pair<std::uint16_t, std::uint8_t> object{
        static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8)), f.data[3]};
    if ((f.data[0] & 0xE3) == 0x23) {  // expedited download, size indicated
      const auto value = static_cast<std::uint32_t>(f.data[4] | (f.data[5] << 8) | (f.data[6] << 16) |
                                                    (static_cast<std::uint32_t>(f.data[7]) << 24));
      if (!downloads.empty() && downloads.back() == object && values.back() == value) continue;  // a retry
      downloads.push_back(object);
      values.push_back(value);
    } else if (f.data[0] == 0x40 && downloads.empty()) {
      checks_before.insert(object);  // a retry on the loaded guest: once
    }
  }
  // First the power stage down (quick stop 0x0002, disable voltage 0), then the drive's own.
  ASSERT_GE(downloads.size(), 9U);
  const std::vector<std::pair<std::uint16_t, std::uint8_t>> expected{
      {od::kControlword, 0}, {od::kControlword, 0}, {0x6073, 0}, {0x607D, 1},
      {0x607D, 2},           {0x6081, 0},           {0x6083, 0}, {0x6072, 0}};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(downloads[i], expected[i]) << "download " << i;
  }
  EXPECT_EQ(values[0], 2U);
  EXPECT_EQ(values[1], 0U);
  EXPECT_EQ(values[2], 1800U);
  EXPECT_EQ(values[3], static_cast<std::uint32_t>(-900000));
  EXPECT_EQ(values[5], 150000U);
  EXPECT_EQ(values[7], 900U);
  EXPECT_EQ(downloads[8], std::make_pair(od::kModesOfOperation, std::uint8_t{0}))
      << "the master's own objects follow the drive's";
  const std::set<std::pair<std::uint16_t, std::uint8_t>> identity{
      {od::kDeviceType, 0}, {od::kIdentity, 1}, {od::kSupportedDriveModes, 0}};
  EXPECT_EQ(checks_before, identity) << "0x1000, 0x1018:1 and 0x6502 are read before the first write";
  // And the drive holds them.
  EXPECT_EQ(rig.master().sdo_read(1, 0x6081, 0), 150000U);
  EXPECT_EQ(static_cast<std::int32_t>(rig.master().sdo_read(1, 0x607D, 1)), -900000);
  EXPECT_EQ(rig.master().sdo_read(0, 0x6081, 0), rig.master().sdo_read(2, 0x6081, 0))
      << "the other drives keep their defaults";
}

// Issue 12: non-default mappings end to end: RPDO1 target first, TPDO1 position first with the
// mode display, TPDO2 the other way round; the drives take them and the master packs and
// decodes them (no malformed frame, the move tracked).
TEST(MasterOnVcan, NonDefaultPdoMappingsWorkEndToEnd) {
  MasterConfig c = master_config();
  for (DriveConfig& d : c.drives) {
    d.rpdo1 = PdoMapping{};
    d.rpdo1.entries[0] = {od::kTargetPosition, 0, 32};
    d.rpdo1.entries[1] = {od::kControlword, 0, 16};
    d.rpdo1.count = 2;
    d.tpdo1 = PdoMapping{};
    d.tpdo1.entries[0] = {od::kPositionActual, 0, 32};
    d.tpdo1.entries[1] = {od::kStatusword, 0, 16};
    d.tpdo1.entries[2] = {od::kModesOfOperationDisplay, 0, 8};
    d.tpdo1.count = 3;
    d.tpdo2 = PdoMapping{};
    d.tpdo2.entries[0] = {od::kFollowingErrorActual, 0, 32};
    d.tpdo2.entries[1] = {od::kVelocityActual, 0, 32};
    d.tpdo2.count = 2;
  }
  Rig rig(c);
  rig.start();
  EXPECT_EQ(rig.master().budget_input().tpdo1_bytes, 7U);
  EXPECT_EQ(rig.master().sdo_read(0, od::kRpdo1Mapping, 1), 0x607A0020U);
  EXPECT_EQ(rig.master().sdo_read(0, od::kTpdo1Mapping, 3), 0x60610008U);
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  const std::uint64_t c0 = rig.out().cycle;
  rig.plan = [&](std::uint64_t cycle) {
    const double s = std::min(1.0, static_cast<double>(cycle - c0) / 40.0);
    const auto x = static_cast<std::int32_t>(50'000.0 * (1.0 - std::cos(std::numbers::pi * s)));
    rig.targets = {kStartCounts + x, kStartCounts - x, kStartCounts};
  };
  rig.run(60);
  const auto& d = rig.out().drives;
  EXPECT_FALSE(rig.out().any_fault) << why(rig.out());
  EXPECT_EQ(rig.out().bus.malformed_frames, 0U);
  EXPECT_NEAR(d[0].position_actual_counts, kStartCounts + 100'000, 50);
  EXPECT_NEAR(d[1].position_actual_counts, kStartCounts - 100'000, 50);
  EXPECT_EQ(d[0].mode_display, 8);
  EXPECT_TRUE(d[0].tpdo2_valid);
  for (std::uint8_t n = 1; n <= 3; ++n) {
    EXPECT_EQ(rig.fake().snapshot(n).power, P::kOperationEnabled);
    EXPECT_EQ(rig.fake().snapshot(n).counters.emcys_sent, 0U) << "node " << int(n) << " sent an EMCY (PDO length?)";
    EXPECT_EQ(rig.fake().snapshot(n).counters.malformed_received, 0U) << "node " << int(n);
  }
}

// Issue 12: a drive with an error stored before this boot (it sends an EMCY after its
// boot-up, 0x1001 is set, it refuses NMT start): reported and refused, or cleared.
TEST(MasterOnVcan, AStoredErrorAtBootIsReportedAndClearedOrRefused) {
  tau::fake::RunnerOptions o = fake_options();
  o.stored_errors = {{3, 0x3210}, {3, 0x5530}};
  {
    Rig rig(master_config(), o);
    try {
      rig.master().start();
      ADD_FAILURE() << "start() must refuse node 3 with its stored errors";
    } catch (const std::runtime_error& e) {
      const std::string w = e.what();
      EXPECT_NE(w.find("drive node 3 has error register 0x1001 = 0x"), std::string::npos) << w;
      EXPECT_NE(w.find("0x5530, 0x3210"), std::string::npos) << w;  // newest first
    }
  }
  MasterConfig c = master_config();
  c.clear_stored_errors = true;
  Rig rig(c, o);
  rig.start();
  const auto& info = rig.master().device_info(2);
  EXPECT_NE(info.error_register, 0);
  ASSERT_GE(info.stored_errors.size(), 2U);
  EXPECT_EQ(info.stored_errors[0] & 0xFFFFU, 0x5530U);
  EXPECT_EQ(info.stored_errors[1] & 0xFFFFU, 0x3210U);
  EXPECT_TRUE(info.errors_cleared);
  EXPECT_EQ(rig.master().sdo_read(2, od::kErrorRegister, 0) & 0xFFU, 0U);
  EXPECT_EQ(rig.master().sdo_read(2, od::kPreDefinedErrorField, 0) & 0xFFU, 0U);
  EXPECT_TRUE(rig.master().device_info(0).stored_errors.empty());
  rig.run(3);
  EXPECT_EQ(rig.fake().snapshot(3).nmt, NmtState::kOperational);
  ASSERT_TRUE(rig.enable());
  EXPECT_EQ(rig.out().drives[2].faults, 0U) << why(rig.out());
}

TEST(MasterOnVcan, StartUpReadsTheDeviceNameAndVersionsBySegmentedUpload) {
  Rig rig;
  rig.start();
  const tau::fake::Identity id{};
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(rig.master().device_info(i).name, id.device_name.data());
    EXPECT_EQ(rig.master().device_info(i).hardware, id.hardware_version.data());
    EXPECT_EQ(rig.master().device_info(i).software, id.software_version.data());
  }
  EXPECT_EQ(rig.master().sdo_read_bytes(0, od::kDeviceName, 0), id.device_name.data());
}

// Issue 12: segmented download, both sides (the master's client, the fake drive's server) on
// the bus: the fake drive's writable string 0x2100 (axis label).
TEST(MasterOnVcan, ALongStringGoesBySegmentedDownloadAndReadsBack) {
  Rig rig;
  rig.start();
  const std::string label = "arm 1, left cell 7, s/n 4711";  // 28 bytes: 4 segments
  rig.master().sdo_write_bytes(0, tau::fake::Drive::kLabelObject, 0, label);
  EXPECT_EQ(rig.master().sdo_read_bytes(0, tau::fake::Drive::kLabelObject, 0), label);
  EXPECT_EQ(rig.master().sdo_read_bytes(1, tau::fake::Drive::kLabelObject, 0), "")
      << "only node 1 was written";
  rig.master().sdo_write_bytes(1, tau::fake::Drive::kLabelObject, 0, "ab");  // expedited
  EXPECT_EQ(rig.master().sdo_read_bytes(1, tau::fake::Drive::kLabelObject, 0), "ab");
  const auto refused = [&](std::uint16_t index, const std::string& text) {
    try {
      rig.master().sdo_write_bytes(2, index, 0, text);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string too_long = refused(tau::fake::Drive::kLabelObject, std::string(33, 'x'));
  EXPECT_NE(too_long.find("aborted with 0x06070012"), std::string::npos) << too_long;
  const std::string read_only = refused(od::kDeviceName, "another name");
  EXPECT_NE(read_only.find("aborted with 0x06010002"), std::string::npos) << read_only;
  // The SDO channel is clean afterwards.
  EXPECT_EQ(rig.master().sdo_read(2, od::kDeviceType, 0), od::kDeviceTypeCia402Servo);
}

// After a controlled stop the master releases the drives: none faults (EMCY 0x8130, heartbeat
// consumer) when its heartbeat stops.
TEST(MasterOnVcan, ReleasedDrivesDoNotFaultWhenTheMasterGoesQuiet) {
  Rig rig;
  rig.start();
  ASSERT_TRUE(rig.enable());
  rig.master().disable_all();
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) {
    for (std::size_t i = 0; i < s.count; ++i) {
      if (s.drives[i].power == tau::cia402::PowerState::kOperationEnabled) return false;
    }
    return true;
  }, 500));
  rig.master().release();
  std::array<std::uint64_t, 3> emcys{};
  for (std::uint8_t n = 1; n <= 3; ++n) {
    const auto snap = rig.fake().snapshot(n);
    EXPECT_EQ(snap.nmt, NmtState::kPreOperational) << "node " << int(n);
    emcys[n - 1] = snap.counters.emcys_sent;
  }
  // The consumer time here is 1 s: watch twice that long for an EMCY that must not come.
  std::this_thread::sleep_for(std::chrono::seconds(2));
  for (std::uint8_t n = 1; n <= 3; ++n) {
    const auto snap = rig.fake().snapshot(n);
    EXPECT_EQ(snap.counters.emcys_sent, emcys[n - 1])
        << "node " << int(n) << " sent EMCY 0x" << std::hex << snap.error_code;
    EXPECT_EQ(snap.nmt, NmtState::kPreOperational) << "node " << int(n);
  }
}

TEST(MasterOnVcan, StartUpWaitsForADriveThatBootsLate) {
  tau::fake::RunnerOptions o = fake_options();
  o.drive.boot_delay_ns = 800 * kMs;
  Rig rig(master_config(), o);
  const std::int64_t t0 = now_ns();
  rig.start();
  EXPECT_GE(now_ns() - t0, 500 * kMs);  // it did wait for the boot-up
  rig.run(5);
  EXPECT_EQ(rig.fake().snapshot(2).nmt, NmtState::kOperational);
}

TEST(MasterOnVcan, StartUpFailsNamingAMissingNode) {
  MasterConfig c = master_config();
  c.drives[2].node_id = 9;  // not simulated
  c.boot_timeout_ms = 400;
  Rig rig(c);
  try {
    rig.master().start();
    ADD_FAILURE() << "start() must fail without node 9";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no boot-up from drive node(s) 9 within 400 ms"), std::string::npos)
        << e.what();
  }
}

TEST(MasterOnVcan, StartUpRefusesAMappingTheDriveDoesNotTake) {
  MasterConfig c = master_config();
  c.drives[0].tpdo1.entries[2] = {0x6077, 0, 16};  // the fake has no torque actual value
  c.drives[0].tpdo1.count = 3;
  Rig rig(c);
  try {
    rig.master().start();
    ADD_FAILURE() << "start() must fail when the drive refuses the mapping";
  } catch (const std::runtime_error& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("drive node 1: SDO write 0x1A00:03"), std::string::npos) << w;
    EXPECT_NE(w.find("aborted with 0x06"), std::string::npos) << w;
  }
}

// ---- enable and CSP ------------------------------------------------------------------------
TEST(MasterOnVcan, EnableAndTrackAMovingTarget) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable()) << "not all drives reached Operation enabled";
  for (std::uint8_t n = 1; n <= 3; ++n) {
    EXPECT_EQ(rig.fake().snapshot(n).power, P::kOperationEnabled);
    // No jump: every target the drive received so far was its own position.
    for (const auto& r : rig.fake().targets(n)) EXPECT_EQ(r.target_counts, kStartCounts) << int(n);
  }
  // A smooth move: 0.5 s of a cosine ramp of 200000 counts (max 630 kcounts/s).
  std::vector<std::int32_t> sent;
  const std::uint64_t c0 = rig.out().cycle;
  rig.plan = [&](std::uint64_t cycle) {
    const double s = std::min(1.0, static_cast<double>(cycle - c0) / 50.0);
    const double x = 100'000.0 * (1.0 - std::cos(std::numbers::pi * s));
    rig.targets = {kStartCounts + static_cast<std::int32_t>(x), kStartCounts - static_cast<std::int32_t>(x),
                   kStartCounts + static_cast<std::int32_t>(x / 2)};
    sent.push_back(rig.targets[0]);
  };
  std::int32_t worst_lag = 0;
  for (int i = 0; i < 80; ++i) {
    rig.cycle();
    const auto& d = rig.out().drives[0];
    ASSERT_TRUE(d.operation_enabled) << why(rig.out());
    EXPECT_EQ(d.target_sent_counts, rig.targets[0]);
    worst_lag = std::max(worst_lag, std::abs(d.target_sent_counts - d.position_actual_counts));
  }
  EXPECT_FALSE(rig.out().any_fault) << faults_text(rig.out().drives[0].faults);
  const auto& d = rig.out().drives;
  EXPECT_NEAR(d[0].position_actual_counts, kStartCounts + 200'000, 50);
  EXPECT_NEAR(d[1].position_actual_counts, kStartCounts - 200'000, 50);
  EXPECT_NEAR(d[2].position_actual_counts, kStartCounts + 100'000, 50);
  EXPECT_LT(worst_lag, 30'000);  // one cycle of latency plus the drive's lag, far below the window
  EXPECT_TRUE(d[0].following_target);
  // The drive took exactly what the master sent, in order, each latched at a SYNC.
  rig.plan = nullptr;  // hold the end point; a few more cycles so the last target is latched
  rig.run(3);
  const auto log = rig.fake().targets(1);
  std::vector<std::int32_t> received;
  for (const auto& r : log) {
    if (!r.superseded && r.controlword == 0x000F) received.push_back(r.target_counts);
  }
  EXPECT_NE(std::search(received.begin(), received.end(), sent.begin(), sent.end()), received.end())
      << "the drive's target log does not contain the " << sent.size() << " targets in order";
}

TEST(MasterOnVcan, ADriveStopsAtTheSoftwarePositionLimitsTheMasterWrote) {
  MasterConfig c = master_config();
  constexpr std::int32_t kLo = kStartCounts - 50'000;
  constexpr std::int32_t kHi = kStartCounts + 50'000;
  c.drives[0].position_limit_min_counts = kLo;
  c.drives[0].position_limit_max_counts = kHi;
  Rig rig(c);
  rig.start();
  // Written at start-up (and read back by the master itself, or start() would have failed).
  EXPECT_EQ(static_cast<std::int32_t>(rig.master().sdo_read(0, od::kSoftwarePositionLimit, 1)), kLo);
  EXPECT_EQ(static_cast<std::int32_t>(rig.master().sdo_read(0, od::kSoftwarePositionLimit, 2)), kHi);
  EXPECT_EQ(rig.master().sdo_read(1, od::kSoftwarePositionLimit, 2), 0x7FFFFFFFU)
      << "drive 2 has none configured: its own (the fake's INT32_MAX) stays";
  rig.run(3);
  ASSERT_TRUE(rig.enable()) << "not all drives reached Operation enabled";
  // Straight to the drive, past its limit by 100000 counts: a smooth 1 s ramp, then hold it.
  const std::uint64_t c0 = rig.out().cycle;
  rig.plan = [&](std::uint64_t cycle) {
    const double s = std::min(1.0, static_cast<double>(cycle - c0) / 50.0);
    rig.targets[0] = kStartCounts + static_cast<std::int32_t>(75'000.0 * (1.0 - std::cos(std::numbers::pi * s)));
    for (std::size_t i = 1; i < 3; ++i) rig.targets[i] = kStartCounts;
  };
  const bool limited = rig.run_until(
      [&](const DriveStates& s) {
        return rig.targets[0] == kStartCounts + 150'000 &&
               (s.drives[0].statusword & tau::cia402::kSwInternalLimit) != 0 &&
               s.drives[0].position_actual_counts >= kHi - 100;
      },
      400);
  ASSERT_TRUE(limited) << "drive 1 at " << rig.out().drives[0].position_actual_counts
                       << " counts, statusword 0x" << std::hex << rig.out().drives[0].statusword
                       << "; " << why(rig.out());
  rig.run(10);
  const DriveState& d = rig.out().drives[0];
  EXPECT_EQ(d.target_sent_counts, kStartCounts + 150'000) << "the master sent it unclamped";
  EXPECT_LE(d.position_actual_counts, kHi) << "the drive stopped at its limit";
  EXPECT_GE(d.position_actual_counts, kHi - 100);
  EXPECT_NE(d.statusword & tau::cia402::kSwInternalLimit, 0) << "statusword bit 11: internal limit active";
  EXPECT_EQ(rig.out().drives[1].statusword & tau::cia402::kSwInternalLimit, 0);
}

TEST(MasterOnVcan, CyclesOnARealSocketDoNotAllocate) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  std::size_t allocations = 0;
  {
    tau::test::AllocationCounter counter;
    for (int i = 0; i < 50; ++i) {
      rig.targets[0] += 100;
      rig.cycle();
    }
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0U);
  EXPECT_TRUE(rig.out().all_enabled) << why(rig.out());
  // The bus figures are the endpoint's own counts, not a second tally.
  EXPECT_EQ(rig.out().bus.tx_frames, rig.channel().stats().tx_frames);
  EXPECT_EQ(rig.out().bus.tx_dropped, rig.channel().stats().tx_dropped);
}

TEST(MasterOnVcan, SyncCounterIsConfiguredAndSent) {
  MasterConfig c = master_config();
  c.sync_counter_overflow = 5;
  Rig rig(c);
  rig.start();
  EXPECT_EQ(rig.master().sdo_read(0, od::kSyncCounterOverflow, 0), 5U);
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  rig.run(12);
  EXPECT_FALSE(rig.out().any_fault) << why(rig.out());  // a wrong SYNC length would be EMCY 0x8240
  const auto log = rig.fake().targets(3);
  ASSERT_GE(log.size(), 10U);
  for (std::size_t i = log.size() - 9; i < log.size(); ++i) {
    ASSERT_GE(log[i].sync_counter, 1);
    ASSERT_LE(log[i].sync_counter, 5);
    EXPECT_EQ(log[i].sync_counter, log[i - 1].sync_counter % 5 + 1) << "record " << i;
  }
}

// ---- faults ---------------------------------------------------------------------------------
TEST(MasterOnVcan, InjectedDriveFaultIsDecodedResetAndReEnabled) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  rig.fake().inject(2, tau::fake::InjectFault{0x2310, false});
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return (s.drives[1].faults & kFaultDrive) != 0; }, 20));
  rig.run(2);
  const DriveState& d = rig.out().drives[1];
  EXPECT_NE(d.faults & kFaultEmcy, 0U);
  EXPECT_EQ(d.last_emcy_code, 0x2310);
  EXPECT_EQ(emcy_code_text(d.last_emcy_code), "continuous over-current");
  EXPECT_EQ(d.power, P::kFault);
  EXPECT_EQ(rig.out().drives[0].request, Request::kQuickStop);  // all stop
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return !s.drives[0].operation_enabled; }, 20));

  rig.master().fault_reset_all();
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return s.drives[1].power == P::kSwitchOnDisabled; }, 30));
  rig.run(3);
  EXPECT_EQ(rig.out().drives[1].faults, 0U) << faults_text(rig.out().drives[1].faults);
  // The fault reset was a rising edge of bit 7: a controlword without it, then with it.
  const auto log = rig.fake().targets(2);
  bool edge = false;
  for (std::size_t i = 1; i < log.size(); ++i) {
    if ((log[i].controlword & 0x80) != 0 && (log[i - 1].controlword & 0x80) == 0) edge = true;
  }
  EXPECT_TRUE(edge);
  ASSERT_TRUE(rig.enable());
  EXPECT_FALSE(rig.out().any_fault);
}

TEST(MasterOnVcan, HeartbeatLossIsDetectedWithinTheConsumerTime) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  rig.fake().inject(3, tau::fake::StopHeartbeat{});
  const std::int64_t t0 = now_ns();
  // Cycle by cycle: when the cycle before the detecting one began, and when the first cycle
  // after the injection ended (the master may read the last heartbeat only then).
  std::int64_t first_end = 0;
  std::int64_t previous_start = t0;
  std::int64_t start = t0;
  bool detected = false;
  for (int i = 0; i < 60 && !detected; ++i) {
    previous_start = start;
    start = now_ns();
    rig.run(1);
    if (first_end == 0) first_end = now_ns();
    detected = (rig.out().drives[2].faults & kFaultHeartbeat) != 0;
  }
  ASSERT_TRUE(detected) << why(rig.out());
  const std::int64_t dt = now_ns() - t0;
  // The last heartbeat came at most 50 ms before the injection; timeout 400 ms. Not early:
  EXPECT_GE(dt, 340 * kMs) << dt / kMs << " ms";
  // and not late: in the first cycle past the deadline, so the cycle before it began before
  // the deadline (last heartbeat read by first_end, plus 400 ms). Wall time alone would also
  // count how late an emulated guest runs the cycles (482 ms in QEMU/TCG beside a busy core).
  EXPECT_LE(previous_start - first_end, 400 * kMs + kPeriodNs)
      << (previous_start - first_end) / kMs << " ms; detected " << dt / kMs << " ms after the injection";
  EXPECT_EQ(rig.out().drives[0].faults & kFaultHeartbeat, 0U);
  rig.fake().inject(3, tau::fake::ClearInjections{});
  rig.run(10);
  rig.master().fault_reset_all();
  rig.run(3);
  EXPECT_EQ(rig.out().drives[2].faults, 0U) << faults_text(rig.out().drives[2].faults);
}

TEST(MasterOnVcan, SilenceAndIgnoredTargetAreDetected) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  rig.fake().inject(1, tau::fake::Silence{});
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return (s.drives[0].faults & kFaultSilent) != 0; }, 20));
  EXPECT_GE(rig.out().drives[0].tpdo1_missed_cycles, 4U);
  rig.fake().inject(1, tau::fake::ClearInjections{});
  rig.run(5);
  rig.master().fault_reset_all();
  rig.run(5);
  // The silent drive missed SYNCs and may have reacted to the SYNC timeout itself: reset again.
  rig.master().fault_reset_all();
  ASSERT_TRUE(rig.enable()) << faults_text(rig.out().drives[0].faults);

  rig.fake().inject(2, tau::fake::IgnoreTarget{});
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return (s.drives[1].faults & kFaultNotFollowing) != 0; }, 40)) << why(rig.out());
  EXPECT_FALSE(rig.out().drives[1].following_target);
}

// Issue 24: a drive that went silent mid-move and answers again is cleared by ONE fault reset
// sent right after its cause went away (as a cell does: "clear", then FAULT_RESET), with no
// cycle in between for the master to see the drive's first answer before the reset.
TEST(MasterOnVcan, ASilentDriveIsClearedByOneResetRightAfterItAnswersAgain) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  std::int64_t step = 0;
  rig.plan = [&](std::uint64_t) {
    ++step;
    for (std::size_t i = 0; i < 3; ++i) {
      if (rig.out().drives[i].operation_enabled) {
        rig.targets[i] = kStartCounts + static_cast<std::int32_t>(200 * step);
      } else {
        rig.targets[i] = rig.out().drives[i].position_actual_counts;
      }
    }
  };
  rig.run(5);
  rig.fake().inject(3, tau::fake::Silence{});
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return (s.drives[2].faults & kFaultSilent) != 0; }, 40))
      << why(rig.out());
  rig.run(3);
  rig.fake().inject(3, tau::fake::ClearInjections{});
  rig.master().fault_reset_all();  // no cycle between: the drive has not answered yet
  ASSERT_TRUE(rig.run_until(
      [](const DriveStates& s) {
        for (std::size_t i = 0; i < s.count; ++i) {
          if (s.drives[i].faults != 0) return false;
        }
        return true;
      },
      100))
      << "still latched after one reset: " << why(rig.out());
  EXPECT_EQ(rig.out().drives[2].tpdo1_missed_cycles, 0U);
  ASSERT_TRUE(rig.enable()) << why(rig.out());
}

TEST(MasterOnVcan, FollowingErrorIsDetected) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  // A jump of 1e6 counts: the axis (2e6 counts/s) needs 0.5 s, the window is 1e5 counts.
  rig.targets[0] += 1'000'000;
  ASSERT_TRUE(rig.run_until(
      [](const DriveStates& s) {
        return (s.drives[0].faults & (kFaultFollowingError | kFaultDrive)) != 0 && s.drives[0].last_emcy_code == 0x8611;
      },
      60));
  EXPECT_EQ(emcy_code_text(rig.out().drives[0].last_emcy_code), "following error");
  EXPECT_NE(rig.out().drives[0].faults & kFaultEmcy, 0U);
}

TEST(MasterOnVcan, MalformedAndForeignFramesAreIgnoredAndCounted) {
  MasterConfig c = master_config();
  c.kernel_filter = false;  // let foreign frames reach user space so they are counted
  Rig rig(c);
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  tau::can::EndpointConfig raw;
  raw.interface = iface();
  tau::can::Endpoint other(raw);
  can_frame f{};
  f.can_id = 0x185;  // TPDO1 of a node we do not have
  f.len = 6;
  ASSERT_EQ(other.send(f), tau::can::TxStatus::kSent);
  f.can_id = 0x181 | CAN_EFF_FLAG;  // 29-bit frame with our TPDO1's low bits
  ASSERT_EQ(other.send(f), tau::can::TxStatus::kSent);
  f.can_id = 0x181 | CAN_RTR_FLAG;
  f.len = 0;
  ASSERT_EQ(other.send(f), tau::can::TxStatus::kSent);
  rig.run(3);
  EXPECT_EQ(rig.out().bus.foreign_frames, 3U);
  EXPECT_EQ(rig.out().bus.malformed_frames, 0U);
  EXPECT_TRUE(rig.out().all_enabled);
  EXPECT_FALSE(rig.out().any_fault);

  const std::int32_t before = rig.out().drives[1].position_actual_counts;
  rig.fake().inject(2, tau::fake::SendMalformed{});
  rig.run(10);
  const DriveState& d = rig.out().drives[1];
  EXPECT_GE(d.malformed_frames, 8U);  // 5-byte TPDO1s, 7-byte TPDO2s, 2-byte heartbeats
  EXPECT_EQ(d.position_actual_counts, before);  // nothing of them was used
  EXPECT_NE(d.faults & kFaultSilent, 0U);       // without a valid TPDO1 the drive is silent
  EXPECT_EQ(rig.out().drives[0].malformed_frames, 0U);
}

TEST(MasterOnVcan, KernelFilterKeepsForeignFramesOut) {
  Rig rig;  // kernel_filter on
  rig.start();
  rig.run(3);
  tau::can::EndpointConfig raw;
  raw.interface = iface();
  tau::can::Endpoint other(raw);
  can_frame f{};
  f.len = 6;
  for (canid_t id : {0x185U, 0x205U, 0x181U | CAN_EFF_FLAG, 0x7E5U}) {
    f.can_id = id;
    ASSERT_EQ(other.send(f), tau::can::TxStatus::kSent);
  }
  rig.run(3);
  EXPECT_EQ(rig.out().bus.foreign_frames, 0U);
  EXPECT_EQ(rig.out().bus.malformed_frames, 0U);
  EXPECT_GT(rig.out().bus.frames_received, 0U);
}

TEST(MasterOnVcan, BusOffAndAFullTxQueueAreSurfaced) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  tau::can::EndpointConfig raw;
  raw.interface = iface();
  tau::can::Endpoint injector(raw);
  can_frame e{};
  e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;  // as a controller driver reports it (canerrsim)
  e.len = CAN_ERR_DLC;
  ASSERT_EQ(injector.send(e), tau::can::TxStatus::kSent);
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return s.bus.fault; }, 10));
  EXPECT_EQ(rig.out().bus.controller, tau::can::ControllerState::kBusOff);
  for (const DriveState& d : rig.out().drives) EXPECT_NE(d.faults & kFaultBus, 0U);
  e.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
  ASSERT_EQ(injector.send(e), tau::can::TxStatus::kSent);
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return s.bus.restarted; }, 10));
  EXPECT_EQ(rig.out().bus.controller, tau::can::ControllerState::kErrorActive);
  rig.master().fault_reset_all();
  rig.run(3);
  EXPECT_FALSE(rig.out().bus.fault);

  // A plug qdisc holds every frame: the TX queue fills, sends fail without blocking, and after
  // tx_drop_fault_threshold drops in a row the bus is in fault.
  const std::string dev = iface();
  if (std::system(("tc qdisc add dev " + dev + " root plug limit 400 2>/dev/null").c_str()) != 0) {
    // (The module may be built in or missing: the tc line below is what must succeed.)
    const int insmod = std::system(
        "insmod /usr/lib/uml/modules/$(uname -r)/kernel/net/sched/sch_plug.ko 2>/dev/null");
    static_cast<void>(insmod);
    ASSERT_EQ(std::system(("tc qdisc add dev " + dev + " root plug limit 400").c_str()), 0);
  }
  const std::int64_t t0 = now_ns();
  const bool faulted = rig.run_until([](const DriveStates& s) { return s.bus.fault; }, 50);
  const std::int64_t dt = now_ns() - t0;
  const DriveStates held = rig.out();
  ASSERT_EQ(std::system(("tc qdisc del dev " + dev + " root").c_str()), 0);
  ASSERT_TRUE(faulted);
  EXPECT_GE(held.bus.tx_dropped + held.bus.tx_failures, 3U);
  EXPECT_LT(dt, 50 * kPeriodNs);  // the cycle never blocked on the full queue
}

TEST(MasterOnVcan, DriveDropsOutAndComesBack) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  const std::uint32_t boots = rig.out().drives[1].boot_ups;
  rig.fake().inject(2, tau::fake::DropOut{800});
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return (s.drives[1].faults & kFaultSilent) != 0; }, 20));
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return (s.drives[1].faults & kFaultHeartbeat) != 0; }, 40))
      << why(rig.out());
  EXPECT_FALSE(rig.out().drives[0].operation_enabled && rig.out().drives[0].request == Request::kEnable);
  // It boots again: reported, reconfigured by SDO from the cycle and started.
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return (s.drives[1].faults & kFaultRemoteReset) != 0; }, 120));
  ASSERT_TRUE(rig.run_until([](const DriveStates& s) { return s.drives[1].configured; }, 100));
  EXPECT_EQ(rig.out().drives[1].boot_ups, boots + 1);
  rig.run(10);
  EXPECT_EQ(rig.fake().snapshot(2).nmt, NmtState::kOperational);
  EXPECT_EQ(rig.master().sdo_read(1, od::kModesOfOperation, 0), 8U);
  rig.master().fault_reset_all();
  rig.run(5);
  rig.master().fault_reset_all();
  ASSERT_TRUE(rig.enable()) << faults_text(rig.out().drives[1].faults);
  EXPECT_FALSE(rig.out().any_fault) << faults_text(rig.out().drives[1].faults);
}

TEST(MasterOnVcan, DrivesWatchTheMasterHeartbeat) {
  Rig rig;
  rig.start();
  rig.run(3);
  ASSERT_TRUE(rig.enable());
  tau::can::EndpointConfig raw;
  raw.interface = iface();
  raw.filters = {tau::can::exact_sff(0x081), tau::can::exact_sff(0x082), tau::can::exact_sff(0x083)};
  tau::can::Endpoint listener(raw);
  // The master stops (no SYNC, no heartbeat): every drive must notice the lost heartbeat.
  const std::int64_t until = now_ns() + 1600 * kMs;  // consumer time 1000 ms
  std::array<bool, 3> heartbeat_emcy{};
  while (now_ns() < until) {
    listener.wait_readable(50);
    tau::can::RxFrame rx{};
    while (listener.receive(rx) == tau::can::RxStatus::kData) {
      Emcy e{};
      if (decode(rx.frame, e) && e.error_code == kEmcyHeartbeat) heartbeat_emcy[e.node - 1] = true;
    }
  }
  EXPECT_EQ(heartbeat_emcy, (std::array<bool, 3>{true, true, true}));
  for (std::uint8_t n = 1; n <= 3; ++n) EXPECT_NE(rig.fake().snapshot(n).power, P::kOperationEnabled);
}

// ---- candump -------------------------------------------------------------------------------
struct Logged {
  canid_t id;
  std::string data;
};

std::string hex_data(const can_frame& f) {
  std::string s;
  char b[4];
  for (int i = 0; i < f.len; ++i) {
    std::snprintf(b, sizeof b, "%02X", f.data[i]);
    s += b;
  }
  return s;
}

TEST(MasterOnVcan, CandumpCaptureMatchesWhatTheMasterSent) {
  const std::string log_path = ::testing::TempDir() + "tau_candump_" + std::to_string(::getpid()) + ".log";
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) ::_exit(126);
    ::dup2(fd, 1);
    // Line-buffered, so the marker below shows up in the file at once.
    ::execlp("stdbuf", "stdbuf", "-oL", "candump", "-L", iface().c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Conditions, not sleeps: candump is listening once it has logged a start marker, and has
  // logged everything once an end marker sent after the master's last frame shows up.
  tau::can::EndpointConfig raw;
  raw.interface = iface();
  tau::can::Endpoint marker(raw);
  auto logged_marker = [&](std::uint8_t tag, int tries) {
    can_frame m{};
    m.can_id = 0x7E0;
    m.len = 1;
    m.data[0] = tag;
    char want[16];
    std::snprintf(want, sizeof want, "7E0#%02X", tag);
    for (int i = 0; i < tries; ++i) {
      if (marker.send(m) != tau::can::TxStatus::kSent) return false;
      ::usleep(50'000);
      std::ifstream in(log_path);
      const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      if (all.find(want) != std::string::npos) return true;
    }
    return false;
  };
  ASSERT_TRUE(logged_marker(0x00, 400)) << "candump did not start within 20 s";
  std::vector<can_frame> sent;
  {
    Rig rig;
    rig.start();
    rig.run(3);
    ASSERT_TRUE(rig.enable());
    rig.plan = [&](std::uint64_t) { rig.targets[0] += 500; };
    rig.run(20);
    rig.master().disable_all();
    rig.run(5);
    sent = rig.channel().sent;
  }
  ASSERT_TRUE(logged_marker(0xFF, 400)) << "candump did not log the end marker within 20 s";
  ::kill(child, SIGINT);
  int status = 0;
  ::waitpid(child, &status, 0);

  // Frames the master sends: NMT, SYNC, RPDO1 (0x201-0x203), SDO requests (0x601-0x603), its
  // heartbeat (0x77F). The fakes never use these identifiers.
  auto from_master = [](canid_t id) {
    return id == 0x000 || id == 0x080 || (id >= 0x201 && id <= 0x203) || (id >= 0x601 && id <= 0x603) ||
           id == 0x77F;
  };
  std::vector<Logged> captured;
  std::ifstream in(log_path);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string stamp, dev, frame;
    ls >> stamp >> dev >> frame;
    const auto hash = frame.find('#');
    if (hash != 3) continue;  // 11-bit data frames only
    const canid_t id = static_cast<canid_t>(std::stoul(frame.substr(0, 3), nullptr, 16));
    if (from_master(id)) captured.push_back({id, frame.substr(4)});
  }
  std::remove(log_path.c_str());
  ASSERT_GT(sent.size(), 50U);
  ASSERT_EQ(captured.size(), sent.size());
  std::size_t syncs = 0;
  std::size_t rpdos = 0;
  for (std::size_t i = 0; i < sent.size(); ++i) {
    ASSERT_EQ(captured[i].id, sent[i].can_id) << "frame " << i;
    ASSERT_EQ(captured[i].data, hex_data(sent[i])) << "frame " << i << " id " << std::hex << sent[i].can_id;
    if (sent[i].can_id == 0x080) ++syncs;
    if (sent[i].can_id >= 0x201 && sent[i].can_id <= 0x203) ++rpdos;
  }
  EXPECT_GE(syncs, 28U);
  EXPECT_GE(rpdos, 3 * 25U);
}

}  // namespace
