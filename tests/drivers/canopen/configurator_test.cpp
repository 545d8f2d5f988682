// Unit tests of the configurator alone: build_steps() (what is checked, written and read back,
// in which order) and the sequencer Configurator::step() over a real SdoClient, with the test as
// the SDO server (an object dictionary in a map, scripted reads, aborts, silence). No master, no
// bus: each frame the sequencer sends is answered here before the next step.
#include "tau/canopen/configurator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <deque>
#include <map>
#include <utility>
#include <vector>

#include "tau/canopen/objects.hpp"

namespace {

using namespace tau::canopen;
namespace cia402 = tau::cia402;
using Kind = SdoError::Kind;
using Key = std::pair<std::uint16_t, std::uint8_t>;

constexpr std::uint8_t kNode = 3;
constexpr std::int64_t kMs = 1'000'000;

MasterConfig one_drive() {
  MasterConfig c;
  DriveConfig d;
  d.node_id = kNode;
  c.drives.push_back(d);
  c.sdo_timeout_ms = 20;
  return c;
}

// ---- build_steps ------------------------------------------------------------------------------
std::vector<SdoStep> steps_of(const DriveConfig& d, const MasterConfig& c) {
  const SdoSteps s = build_steps(d, c);
  return {s.steps.begin(), s.steps.begin() + static_cast<std::ptrdiff_t>(s.count)};
}

std::vector<Key> objects_of(const std::vector<SdoStep>& steps, bool read) {
  std::vector<Key> out;
  for (const SdoStep& s : steps) {
    if (s.read == read) out.emplace_back(s.index, s.subindex);
  }
  return out;
}

/// Position of the first step on index:sub (read or written); steps.size() if none.
std::size_t position(const std::vector<SdoStep>& steps, std::uint16_t index, std::uint8_t sub = 0) {
  const auto it = std::find_if(steps.begin(), steps.end(), [&](const SdoStep& s) {
    return s.index == index && s.subindex == sub;
  });
  return static_cast<std::size_t>(it - steps.begin());
}

TEST(BuildSteps, ChecksWhatTheNodeIsBeforeWritingAnything) {
  MasterConfig c = one_drive();
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);

  ASSERT_GE(sut.size(), 3U);
  EXPECT_TRUE(sut[0].read);
  EXPECT_EQ(Key(sut[0].index, sut[0].subindex), Key(od::kDeviceType, 0));
  EXPECT_EQ(sut[0].value, 402U) << "the low 16 bits: the CiA 402 profile";
  EXPECT_EQ(sut[0].mask, 0xFFFFU);
  EXPECT_TRUE(sut[1].read);
  EXPECT_EQ(Key(sut[1].index, sut[1].subindex), Key(od::kSupportedDriveModes, 0));
  EXPECT_EQ(sut[1].value, 1U << 7) << "bit 7: cyclic synchronous position";
  EXPECT_EQ(sut[1].mask, 1U << 7);
  EXPECT_FALSE(sut[2].read) << "writes only after the checks";
  EXPECT_EQ(position(sut, od::kIdentity, 1), sut.size()) << "no identity configured: not read";
}

TEST(BuildSteps, ReadsTheConfiguredIdentityFieldsOnly) {
  MasterConfig c = one_drive();
  c.drives[0].vendor_id = 0x00000A1D;
  c.drives[0].revision = 0x00010000;
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);

  ASSERT_GE(sut.size(), 4U);
  EXPECT_EQ(Key(sut[1].index, sut[1].subindex), Key(od::kIdentity, 1));
  EXPECT_EQ(sut[1].value, 0x00000A1DU);
  EXPECT_EQ(sut[1].mask, 0xFFFFFFFFU);
  EXPECT_STREQ(sut[1].what, "vendor-ID");
  EXPECT_EQ(Key(sut[2].index, sut[2].subindex), Key(od::kIdentity, 3));
  EXPECT_EQ(sut[2].value, 0x00010000U);
  EXPECT_EQ(position(sut, od::kIdentity, 2), sut.size()) << "product code not configured";
  for (std::size_t i = 0; i < 4; ++i) EXPECT_TRUE(sut[i].read) << "step " << i;
}

TEST(BuildSteps, BringsThePowerStageDownBeforeTheParameters) {
  MasterConfig c = one_drive();
  c.quick_stop_wait_ms = 700;
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);
  const std::size_t at = position(sut, od::kControlword);

  ASSERT_LT(at + 3, sut.size());
  EXPECT_EQ(sut[at].value, cia402::kCmdQuickStop);
  EXPECT_FALSE(sut[at].read);
  // Polled: statusword bit 2 must go to 0; quietly on after the quick stop, failing after the
  // disable voltage.
  const SdoStep& after_quick_stop = sut[at + 1];
  EXPECT_TRUE(after_quick_stop.read);
  EXPECT_EQ(after_quick_stop.index, od::kStatusword);
  EXPECT_EQ(after_quick_stop.mask, cia402::kSwOperationEnabled);
  EXPECT_EQ(after_quick_stop.value, 0U);
  EXPECT_EQ(after_quick_stop.poll_ms, 700);
  EXPECT_TRUE(after_quick_stop.give_up_quietly);
  EXPECT_EQ(sut[at + 2].index, od::kControlword);
  EXPECT_EQ(sut[at + 2].value, cia402::kCmdDisableVoltage);
  EXPECT_EQ(sut[at + 3].index, od::kStatusword);
  EXPECT_EQ(sut[at + 3].poll_ms, 700);
  EXPECT_FALSE(sut[at + 3].give_up_quietly);
}

TEST(BuildSteps, WritesTheDrivesOwnParametersInOrderBeforeTheMastersObjects) {
  MasterConfig c = one_drive();
  c.drives[0].parameters = {{0x6081, 0, 4, 150000, "a.toml:3"},
                            {0x607D, 1, 4, 0xFFF24460, "a.toml:4"},
                            {0x2001, 2, 1, 7, "a.toml:5"}};
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);
  const std::size_t first = position(sut, 0x6081);

  ASSERT_LT(first + 2, sut.size());
  EXPECT_GT(first, position(sut, od::kControlword)) << "after the power stage is down";
  EXPECT_EQ(Key(sut[first + 1].index, sut[first + 1].subindex), Key(0x607D, 1));
  EXPECT_EQ(sut[first + 1].value, 0xFFF24460U);
  EXPECT_EQ(Key(sut[first + 2].index, sut[first + 2].subindex), Key(0x2001, 2));
  EXPECT_EQ(sut[first + 2].size, 1);
  EXPECT_LT(first + 2, position(sut, od::kModesOfOperation)) << "before the master's objects";
}

TEST(BuildSteps, WritesThePositionLimitsAfterTheParametersAndReadsThemBack) {
  MasterConfig c = one_drive();
  c.drives[0].parameters = {{0x607D, 1, 4, 0xFFF24460, "a.toml:4"}};
  c.drives[0].position_limit_min_counts = -2'000'000;
  c.drives[0].position_limit_max_counts = 3'000'000;
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);
  const std::size_t dcf = position(sut, 0x607D, 1);
  ASSERT_LT(dcf + 4, sut.size());

  // The DCF's own 0x607D:1 first, then the master's limits over it, then both read back.
  const auto as_u32 = [](std::int32_t v) { return static_cast<std::uint32_t>(v); };
  EXPECT_EQ(sut[dcf].value, 0xFFF24460U);
  EXPECT_FALSE(sut[dcf + 1].read);
  EXPECT_EQ(Key(sut[dcf + 1].index, sut[dcf + 1].subindex), Key(0x607D, 1));
  EXPECT_EQ(sut[dcf + 1].value, as_u32(-2'000'000));
  EXPECT_EQ(Key(sut[dcf + 2].index, sut[dcf + 2].subindex), Key(0x607D, 2));
  EXPECT_EQ(sut[dcf + 2].value, 3'000'000U);
  for (std::size_t k : {dcf + 3, dcf + 4}) {
    EXPECT_TRUE(sut[k].read);
    EXPECT_EQ(sut[k].index, 0x607D);
    EXPECT_EQ(sut[k].size, 4);
    EXPECT_EQ(sut[k].mask, 0xFFFFFFFFU);
  }
  EXPECT_EQ(sut[dcf + 3].value, as_u32(-2'000'000));
  EXPECT_EQ(sut[dcf + 4].value, 3'000'000U);
  EXPECT_LT(dcf + 4, position(sut, od::kModesOfOperation));

  c.drives[0].position_limit_min_counts = 0;
  c.drives[0].position_limit_max_counts = 0;
  const std::vector<SdoStep> none = steps_of(c.drives[0], c);
  EXPECT_EQ(std::count_if(none.begin(), none.end(),
                          [](const SdoStep& st) { return st.index == 0x607D; }),
            1)
      << "no limits configured: only the DCF's write";
}

TEST(BuildSteps, WritesCspAndReadsItBackThenTheMastersObjects) {
  MasterConfig c = one_drive();
  c.cycle_period_ns = 2'000'000;
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);
  const std::size_t mode = position(sut, od::kModesOfOperation);

  ASSERT_LT(mode + 1, sut.size());
  EXPECT_EQ(sut[mode].value, 8U);
  EXPECT_TRUE(sut[mode + 1].read);
  EXPECT_EQ(sut[mode + 1].index, od::kModesOfOperationDisplay);
  EXPECT_EQ(sut[mode + 1].value, 8U);
  EXPECT_EQ(sut[mode + 1].size, 1);
  EXPECT_EQ(sut[position(sut, od::kInterpolationTimePeriod, 1)].value, 2U);  // 2 x 10^-3 s
  EXPECT_EQ(sut[position(sut, od::kCommunicationCyclePeriod)].value, 2000U) << "[us]";
  EXPECT_EQ(sut[position(sut, od::kConsumerHeartbeatTime, 1)].value, (127U << 16) | 200U);
  EXPECT_EQ(sut.back().index, od::kProducerHeartbeatTime) << "the heartbeat last";
  EXPECT_EQ(sut.back().value, 50U);
  EXPECT_EQ(objects_of(sut, true).size(), 5U) << "2 checks, 2 polls, the mode";
}

TEST(BuildSteps, MapsEachPdoByTheCia301Procedure) {
  MasterConfig c = one_drive();
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);
  const std::size_t at = position(sut, od::kTpdo1Communication, 1);
  constexpr std::uint32_t kCob = 0x40000000U | (kCobTpdo1Base + kNode);  // no RTR

  ASSERT_LT(at + 6, sut.size());
  // Disable (bit 31), type, count 0, the entries, the count, enable.
  const std::vector<std::pair<Key, std::uint32_t>> expected = {
      {{od::kTpdo1Communication, 1}, 0x80000000U | kCob},
      {{od::kTpdo1Communication, 2}, 1U},
      {{od::kTpdo1Mapping, 0}, 0U},
      {{od::kTpdo1Mapping, 1}, 0x60410010U},
      {{od::kTpdo1Mapping, 2}, 0x60640020U},
      {{od::kTpdo1Mapping, 0}, 2U},
      {{od::kTpdo1Communication, 1}, kCob},
  };
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(Key(sut[at + i].index, sut[at + i].subindex), expected[i].first) << "step " << i;
    EXPECT_EQ(sut[at + i].value, expected[i].second) << "step " << i;
    EXPECT_FALSE(sut[at + i].read);
  }
  EXPECT_EQ(sut[position(sut, od::kRpdo1Communication, 1)].value,
            0x80000000U | (kCobRpdo1Base + kNode))
      << "an RPDO's bit 30 is reserved";
  EXPECT_EQ(sut[position(sut, od::kTpdo2Communication, 2)].value, 10U) << "every 10th SYNC";
}

TEST(BuildSteps, WithoutMappingWritesOnlyTpdo2sRateAndATpdo2ThatIsOffIsDisabled) {
  MasterConfig c = one_drive();
  c.write_pdo_mapping = false;
  std::vector<SdoStep> sut = steps_of(c.drives[0], c);
  EXPECT_EQ(position(sut, od::kTpdo1Mapping), sut.size());
  EXPECT_EQ(position(sut, od::kRpdo1Communication, 1), sut.size());
  EXPECT_EQ(sut[position(sut, od::kTpdo2Communication, 2)].value, 10U);

  c.drives[0].tpdo2_every_n_syncs = 0;
  sut = steps_of(c.drives[0], c);
  const std::size_t off = position(sut, od::kTpdo2Communication, 1);
  ASSERT_LT(off, sut.size());
  EXPECT_EQ(sut[off].value, 0x80000000U | 0x40000000U | (kCobTpdo2Base + kNode));
  EXPECT_EQ(position(sut, od::kTpdo2Communication, 2), sut.size());
}

TEST(BuildSteps, ASyncCounterClearsTheCyclePeriodBeforeItsOverflowIsWritten) {
  MasterConfig c = one_drive();
  c.sync_counter_overflow = 16;
  const std::vector<SdoStep> sut = steps_of(c.drives[0], c);
  const std::size_t overflow = position(sut, od::kSyncCounterOverflow);
  ASSERT_LT(overflow, sut.size());
  ASSERT_GT(overflow, 0U);
  EXPECT_EQ(sut[overflow].value, 16U);
  EXPECT_EQ(sut[overflow - 1].index, od::kCommunicationCyclePeriod);
  EXPECT_EQ(sut[overflow - 1].value, 0U) << "0x1019 may only change while 0x1006 = 0";
}

// ---- the sequencer ----------------------------------------------------------------------------
class Frames final : public FrameSink {
 public:
  void transmit(const can_frame& frame) noexcept override { sent.push_back(frame); }
  std::vector<can_frame> sent;
};

/// The drive's SDO server: an object dictionary, reads scripted per object, aborts per index.
struct Server {
  std::map<Key, std::uint32_t> od;
  std::map<Key, std::deque<std::uint32_t>> script;  ///< the next reads (the last one stays)
  std::map<std::uint16_t, std::uint32_t> aborts;    ///< index -> abort code
  bool silent = false;
  std::vector<Sdo> requests;  ///< every SDO request, in order (aborts by the client too)

  /// The answer to `f`, if it is an SDO request that gets one.
  bool answer(const can_frame& f, Sdo& out) {
    Sdo r{};
    if (!decode(f, r) || f.can_id != kCobSdoRequestBase + kNode) return false;
    requests.push_back(r);
    if (silent || r.kind == SdoKind::kAbortByClient) return false;
    out = Sdo{kNode, SdoKind::kDownloadResponse, r.index, r.subindex, 0, 0};
    if (const auto a = aborts.find(r.index); a != aborts.end()) {
      out.kind = SdoKind::kAbortByServer;
      out.value = a->second;
    } else if (r.kind == SdoKind::kDownloadRequest) {
      od[{r.index, r.subindex}] = r.value;
    } else if (auto& s = script[{r.index, r.subindex}]; !s.empty()) {
      out = Sdo{kNode, SdoKind::kUploadResponse, r.index, r.subindex, 4, s.front()};
      if (s.size() > 1) s.pop_front();
    } else if (const auto v = od.find({r.index, r.subindex}); v != od.end()) {
      out = Sdo{kNode, SdoKind::kUploadResponse, r.index, r.subindex, 4, v->second};
    } else {
      out.kind = SdoKind::kAbortByServer;
      out.value = kSdoAbortNoObject;
    }
    return true;
  }
};

SdoStep write_step(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                   std::uint8_t size = 4) {
  return SdoStep{false, index, sub, size, value};
}
SdoStep read_step(std::uint16_t index, std::uint8_t sub, std::uint32_t expect,
                  std::uint8_t size = 4, std::uint32_t mask = 0xFFFFFFFFU) {
  return SdoStep{true, index, sub, size, expect, mask, "the check"};
}

class ConfiguratorTest : public ::testing::Test {
 protected:
  void use(std::initializer_list<SdoStep> steps) {
    SdoSteps s;
    for (const SdoStep& step : steps) s.steps[s.count++] = step;
    sut_ = Configurator(kNode, s);
    sut_.begin(sdo_);
  }

  /// One step at `now_`, then the server answers what was sent; time moves on by 1 ms.
  Configurator::Progress step() {
    const std::size_t before = frames_.sent.size();
    const Configurator::Progress p = sut_.step(sdo_, now_, frames_);
    for (std::size_t i = before; i < frames_.sent.size(); ++i) {
      Sdo answer{};
      can_frame reply{};
      if (server_.answer(frames_.sent[i], answer)) (void)sdo_.on_response(answer, reply);
    }
    now_ += kMs;
    return p;
  }

  /// Steps until the sequencer is no longer busy (at most `limit` steps).
  Configurator::Progress run(int limit = 10'000) {
    Configurator::Progress p = Configurator::Progress::kBusy;
    for (int i = 0; i < limit && p == Configurator::Progress::kBusy; ++i) p = step();
    return p;
  }

  SdoClient sdo_{kNode, 20, 2};
  Configurator sut_;
  Frames frames_;
  Server server_;
  std::int64_t now_ = 1'000 * kMs;
};

TEST_F(ConfiguratorTest, SendsEnterPreOperationalFirstThenOneRequestAtATime) {
  use({write_step(0x2000, 1, 5), write_step(0x2000, 2, 6)});
  server_.silent = true;

  EXPECT_EQ(sut_.step(sdo_, now_, frames_), Configurator::Progress::kBusy);

  ASSERT_EQ(frames_.sent.size(), 2U);
  Nmt nmt{};
  ASSERT_TRUE(decode(frames_.sent[0], nmt)) << "NMT first: a Stopped drive does not answer SDO";
  EXPECT_EQ(nmt.command, NmtCommand::kEnterPreOperational);
  EXPECT_EQ(nmt.node, kNode);
  Sdo first{};
  ASSERT_TRUE(decode(frames_.sent[1], first));
  EXPECT_EQ(first.index, 0x2000);
  EXPECT_EQ(first.subindex, 1);
  EXPECT_EQ(sut_.step(sdo_, now_ + kMs, frames_), Configurator::Progress::kBusy);
  EXPECT_EQ(frames_.sent.size(), 2U) << "nothing more while the first is unanswered";
}

TEST_F(ConfiguratorTest, RunsTheStepsInOrderAndIsDoneOnce) {
  server_.od[{0x2001, 0}] = 7;
  use({write_step(0x2000, 1, 5), read_step(0x2001, 0, 7), write_step(0x2000, 2, 0xABCD, 2)});

  EXPECT_EQ(run(), Configurator::Progress::kDone);

  EXPECT_FALSE(sut_.running());
  EXPECT_EQ(server_.od[Key(0x2000, 1)], 5U);
  EXPECT_EQ(server_.od[Key(0x2000, 2)], 0xABCDU);
  ASSERT_EQ(server_.requests.size(), 3U);
  EXPECT_EQ(server_.requests[0].kind, SdoKind::kDownloadRequest);
  EXPECT_EQ(server_.requests[1].kind, SdoKind::kUploadRequest);
  EXPECT_EQ(server_.requests[2].size, 2);
  EXPECT_EQ(step(), Configurator::Progress::kIdle);
}

TEST_F(ConfiguratorTest, AReadBackOtherThanExpectedFailsAndStopsTheList) {
  server_.od[{od::kModesOfOperationDisplay, 0}] = 1;
  use({read_step(od::kModesOfOperationDisplay, 0, 8, 1), write_step(0x2000, 1, 5)});

  EXPECT_EQ(run(), Configurator::Progress::kFailed);

  EXPECT_EQ(sdo_.error(), (SdoError{.node = kNode,
                                    .index = od::kModesOfOperationDisplay,
                                    .subindex = 0,
                                    .read = true,
                                    .kind = Kind::kReadBack,
                                    .value = 1,
                                    .expected = 8,
                                    .mask = 0xFFFFFFFFU}));
  EXPECT_EQ(server_.od.count(Key(0x2000, 1)), 0U) << "nothing written after the failed check";
  EXPECT_FALSE(sut_.running());
}

TEST_F(ConfiguratorTest, AReadIsComparedInTheObjectsSizeAndUnderItsMask) {
  server_.od[{0x6061, 0}] = 0xFFFFFF08;  // an answer without the size: junk past the byte
  server_.od[{0x1000, 0}] = 0x00020192;
  use({read_step(0x6061, 0, 8, 1), read_step(0x1000, 0, 402, 4, 0xFFFF)});

  EXPECT_EQ(run(), Configurator::Progress::kDone);
}

TEST_F(ConfiguratorTest, AnAbortFailsNamingTheObjectAndTheCode) {
  server_.aborts[0x60C2] = kSdoAbortDeviceState;
  use({write_step(0x2000, 1, 5), write_step(0x60C2, 1, 1, 1), write_step(0x2000, 2, 6)});

  EXPECT_EQ(run(), Configurator::Progress::kFailed);

  EXPECT_EQ(sdo_.error(), (SdoError{.node = kNode,
                                    .index = 0x60C2,
                                    .subindex = 1,
                                    .read = false,
                                    .kind = Kind::kAbort,
                                    .abort_code = kSdoAbortDeviceState}));
  EXPECT_EQ(server_.od.count(Key(0x2000, 2)), 0U);
}

TEST_F(ConfiguratorTest, ASilentDriveFailsAsATimeoutAfterTheRetries) {
  server_.silent = true;
  use({write_step(0x2000, 1, 5)});

  EXPECT_EQ(run(), Configurator::Progress::kFailed);

  EXPECT_EQ(sdo_.error().kind, Kind::kTimeout);
  EXPECT_EQ(sdo_.error().abort_code, kSdoAbortTimeout);
  const auto tries =
      std::count_if(server_.requests.begin(), server_.requests.end(),
                    [](const Sdo& r) { return r.kind == SdoKind::kDownloadRequest; });
  EXPECT_EQ(tries, 3) << "one request and two retries";
  EXPECT_GE(now_ - 1'000 * kMs, 3 * 20 * kMs);
}

TEST_F(ConfiguratorTest, APolledReadIsAskedAgainEveryPollPeriodUntilItHolds) {
  server_.script[{od::kStatusword, 0}] = {0x0637, 0x0637, 0x0637, 0x0240};  // enabled, then not
  SdoStep poll = read_step(od::kStatusword, 0, 0, 2, cia402::kSwOperationEnabled);
  poll.poll_ms = 500;
  use({poll, write_step(0x2000, 1, 5)});
  std::vector<std::int64_t> asked;  // when each read went out
  Configurator::Progress p = Configurator::Progress::kBusy;
  for (int i = 0; i < 1000 && p == Configurator::Progress::kBusy; ++i) {
    const std::size_t before = server_.requests.size();
    const std::int64_t at = now_;
    p = step();
    if (server_.requests.size() > before && server_.requests.back().index == od::kStatusword) {
      asked.push_back(at);
    }
  }

  EXPECT_EQ(p, Configurator::Progress::kDone);
  ASSERT_EQ(asked.size(), 4U);
  for (std::size_t i = 1; i < asked.size(); ++i) {
    EXPECT_GE(asked[i] - asked[i - 1], Configurator::kPollPeriodNs) << "read " << i;
  }
  EXPECT_EQ(server_.od[Key(0x2000, 1)], 5U);
}

TEST_F(ConfiguratorTest, APollThatNeverHoldsFailsAfterItsTime) {
  server_.script[{od::kStatusword, 0}] = {0x0637};  // stays enabled
  SdoStep poll = read_step(od::kStatusword, 0, 0, 2, cia402::kSwOperationEnabled);
  poll.poll_ms = 100;
  use({poll, write_step(0x2000, 1, 5)});
  const std::int64_t began = now_;

  EXPECT_EQ(run(), Configurator::Progress::kFailed);

  EXPECT_GE(now_ - began, 100 * kMs);
  EXPECT_LT(now_ - began, 200 * kMs);
  EXPECT_EQ(sdo_.error().kind, Kind::kReadBack);
  EXPECT_EQ(sdo_.error().value, 0x0637U);
  EXPECT_EQ(sdo_.error().mask, cia402::kSwOperationEnabled);
  EXPECT_EQ(server_.od.count(Key(0x2000, 1)), 0U);
}

TEST_F(ConfiguratorTest, AQuietPollThatNeverHoldsGoesOnToTheNextStep) {
  server_.script[{od::kStatusword, 0}] = {0x0637};
  SdoStep poll = read_step(od::kStatusword, 0, 0, 2, cia402::kSwOperationEnabled);
  poll.poll_ms = 100;
  poll.give_up_quietly = true;
  use({poll, write_step(0x2000, 1, 5)});

  EXPECT_EQ(run(), Configurator::Progress::kDone);

  EXPECT_EQ(server_.od[Key(0x2000, 1)], 5U);
}

TEST_F(ConfiguratorTest, BeginStartsTheListAgainFromTheTop) {
  server_.silent = true;
  use({write_step(0x2000, 1, 5), write_step(0x2000, 2, 6)});
  (void)step();
  server_.silent = false;
  server_.requests.clear();
  frames_.sent.clear();

  sut_.begin(sdo_);
  EXPECT_EQ(run(), Configurator::Progress::kDone);

  Nmt nmt{};
  ASSERT_FALSE(frames_.sent.empty());
  EXPECT_TRUE(decode(frames_.sent[0], nmt)) << "enter pre-operational again";
  ASSERT_EQ(server_.requests.size(), 2U) << "the transfer in flight was forgotten, not retried";
  EXPECT_EQ(server_.requests[0].subindex, 1);
  EXPECT_EQ(server_.requests[1].subindex, 2);
}

// The steps build_steps() makes, run against a server that has what they check: done, and
// every write landed.
TEST_F(ConfiguratorTest, TheMastersOwnStepsRunToDoneOnAServerThatPassesTheChecks) {
  const MasterConfig c = one_drive();
  const SdoSteps steps = build_steps(c.drives[0], c);
  server_.od[{od::kDeviceType, 0}] = od::kDeviceTypeCia402Servo;
  server_.od[{od::kSupportedDriveModes, 0}] = 1U << 7;
  server_.od[{od::kStatusword, 0}] = 0x0240;  // switch on disabled
  server_.od[{od::kModesOfOperationDisplay, 0}] = 8;
  sut_ = Configurator(kNode, steps);
  sut_.begin(sdo_);

  EXPECT_EQ(run(), Configurator::Progress::kDone);

  for (std::size_t i = 0; i < steps.count; ++i) {
    const SdoStep& s = steps.steps[i];
    if (!s.read && s.index != od::kControlword) {  // the last write of each object stays
      EXPECT_NE(server_.od.count(Key(s.index, s.subindex)), 0U) << std::hex << s.index;
    }
  }
  EXPECT_EQ(server_.od[Key(od::kProducerHeartbeatTime, 0)], 50U);
  EXPECT_EQ(server_.od[Key(od::kControlword, 0)], cia402::kCmdDisableVoltage);
}

}  // namespace
