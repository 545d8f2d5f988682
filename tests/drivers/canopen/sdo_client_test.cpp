// Unit tests of the SDO client alone (as lely-core's test-csdo.cpp tests its client): the test
// is the server. It decodes each frame the client hands back and answers with the server's
// message; time comes in as numbers. Expedited and segmented upload and download, aborts by
// the server, protocol errors the client aborts itself (toggle, sizes), timeouts with their
// abort and retries, stale answers, and the failed transfer as SdoError and as text.
#include "tau/canopen/sdo_client.hpp"

#include <gtest/gtest.h>

#include <string>

namespace {

using namespace tau::canopen;
using Kind = SdoError::Kind;

constexpr std::uint8_t kNode = 2;
constexpr std::uint32_t kTimeoutMs = 20;
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kT0 = 5'000 * kMs;

/// The client's request in `f`, decoded as the server sees it.
Sdo request_of(const can_frame& f) {
  Sdo s{};
  EXPECT_TRUE(decode(f, s)) << "not an SDO request: id 0x" << std::hex << f.can_id;
  EXPECT_EQ(f.can_id, kCobSdoRequestBase + kNode);
  return s;
}

Sdo server(SdoKind kind, std::uint16_t index, std::uint8_t sub, std::uint8_t size = 0,
           std::uint32_t value = 0) {
  return Sdo{kNode, kind, index, sub, size, value};
}

SdoSegment segment(bool toggle, std::string_view bytes, bool last) {
  SdoSegment s{kNode, toggle, last};
  s.length = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) s.data[i] = static_cast<std::uint8_t>(bytes[i]);
  return s;
}

class SdoClientTest : public ::testing::Test {
 protected:
  /// pump() at `now`, which must send: the frame.
  can_frame pump(std::int64_t now = kT0) {
    can_frame f{};
    EXPECT_TRUE(sut_.pump(now, f)) << "nothing sent at " << now;
    return f;
  }

  SdoClient sut_{kNode, kTimeoutMs, 2};
  can_frame out_{};
};

// ---- expedited -------------------------------------------------------------------------------
TEST_F(SdoClientTest, AnExpeditedUploadReturnsTheValueAndItsBytes) {
  sut_.begin(true, 0x6061, 0, 0, 0);
  const Sdo req = request_of(pump());
  EXPECT_EQ(req.kind, SdoKind::kUploadRequest);
  EXPECT_EQ(req.index, 0x6061);
  EXPECT_EQ(req.subindex, 0);
  EXPECT_TRUE(sut_.pending());

  EXPECT_FALSE(sut_.on_response(server(SdoKind::kUploadResponse, 0x6061, 0, 1, 8), out_));

  EXPECT_EQ(sut_.result(), SdoResult::kDone);
  EXPECT_EQ(sut_.transfer().value, 8U);
  EXPECT_EQ(sut_.data(), std::string(1, '\x08'));
  EXPECT_FALSE(sut_.failed());
}

TEST_F(SdoClientTest, AnExpeditedDownloadSendsTheValueInItsSize) {
  sut_.begin(false, 0x6060, 0, 8, 1);
  const can_frame f = pump();
  const Sdo req = request_of(f);
  EXPECT_EQ(req.kind, SdoKind::kDownloadRequest);
  EXPECT_EQ(req.size, 1);
  EXPECT_EQ(req.value, 8U);
  EXPECT_EQ(f.data[0], 0x2F);  // ccs 1, expedited, size indicated, 3 unused bytes

  EXPECT_FALSE(sut_.on_response(server(SdoKind::kDownloadResponse, 0x6060, 0), out_));

  EXPECT_EQ(sut_.result(), SdoResult::kDone);
}

TEST_F(SdoClientTest, ARequestIsSentOnceUntilItsDeadline) {
  sut_.begin(true, 0x1000, 0, 0, 0);
  (void)pump(kT0);
  EXPECT_FALSE(sut_.pump(kT0, out_));
  EXPECT_FALSE(sut_.pump(kT0 + kTimeoutMs * kMs - 1, out_));
  EXPECT_TRUE(sut_.pending());
}

TEST_F(SdoClientTest, AnswersForAnotherObjectOrOfTheWrongKindAreIgnored) {
  sut_.begin(false, 0x6060, 0, 8, 1);
  (void)pump();
  EXPECT_FALSE(sut_.on_response(server(SdoKind::kDownloadResponse, 0x6061, 0), out_));
  EXPECT_FALSE(sut_.on_response(server(SdoKind::kDownloadResponse, 0x6060, 1), out_));
  EXPECT_FALSE(
      sut_.on_response(server(SdoKind::kUploadResponse, 0x6060, 0, 1, 8), out_));  // a write
  EXPECT_TRUE(sut_.pending());
  EXPECT_FALSE(sut_.on_response(server(SdoKind::kDownloadResponse, 0x6060, 0), out_));
  EXPECT_EQ(sut_.result(), SdoResult::kDone);
}

TEST_F(SdoClientTest, AnAnswerBeforeTheRequestOrAfterResetIsIgnored) {
  sut_.begin(true, 0x1000, 0, 0, 0);
  EXPECT_FALSE(sut_.on_response(server(SdoKind::kUploadResponse, 0x1000, 0, 4, 0x192), out_));
  EXPECT_TRUE(sut_.pending()) << "taken before it was asked";
  (void)pump();
  sut_.reset();
  EXPECT_FALSE(sut_.on_response(server(SdoKind::kUploadResponse, 0x1000, 0, 4, 0x192), out_));
  EXPECT_EQ(sut_.result(), SdoResult::kIdle);
}

// ---- aborts, timeouts and the error -----------------------------------------------------------
TEST_F(SdoClientTest, AServerAbortFailsWithItsCodeNamingNodeAndObject) {
  sut_.begin(false, 0x60C2, 1, 20, 1);
  (void)pump();

  EXPECT_FALSE(
      sut_.on_response(server(SdoKind::kAbortByServer, 0x60C2, 1, 0, kSdoAbortValueTooHigh), out_));

  EXPECT_EQ(sut_.result(), SdoResult::kAborted);
  EXPECT_TRUE(sut_.failed());
  EXPECT_EQ(sut_.error(), (SdoError{.node = kNode,
                                    .index = 0x60C2,
                                    .subindex = 1,
                                    .read = false,
                                    .kind = Kind::kAbort,
                                    .abort_code = kSdoAbortValueTooHigh}));
  EXPECT_EQ(sut_.error_text("(configuration refused)"),
            "drive node 2: SDO write 0x60C2:01 = 20 aborted with 0x06090031 (value of parameter "
            "written too high (download only)) (configuration refused)");
}

TEST_F(SdoClientTest, ATimedOutRequestIsAbortedBeforeEachRetryThenFails) {
  sut_.begin(true, 0x2000, 3, 0, 0);
  std::int64_t now = kT0;
  for (int attempt = 0; attempt < 3; ++attempt) {
    EXPECT_EQ(request_of(pump(now)).kind, SdoKind::kUploadRequest) << "try " << attempt;
    now += kTimeoutMs * kMs;
    const Sdo abort = request_of(pump(now));  // the timed-out request is aborted first
    EXPECT_EQ(abort.kind, SdoKind::kAbortByClient) << "try " << attempt;
    EXPECT_EQ(abort.value, kSdoAbortTimeout);
    EXPECT_EQ(abort.index, 0x2000);
    EXPECT_EQ(abort.subindex, 3);
  }

  EXPECT_EQ(sut_.result(), SdoResult::kTimedOut);
  EXPECT_FALSE(sut_.pump(now + 100 * kMs, out_)) << "gave up: nothing more is sent";
  EXPECT_EQ(sut_.error(), (SdoError{.node = kNode,
                                    .index = 0x2000,
                                    .subindex = 3,
                                    .read = true,
                                    .kind = Kind::kTimeout,
                                    .abort_code = kSdoAbortTimeout}));
  EXPECT_EQ(sut_.error_text(nullptr),
            "drive node 2: SDO read 0x2000:03: no response within 20 ms (3 tries)");
}

TEST_F(SdoClientTest, AnAnswerToARetryCompletesTheTransfer) {
  sut_.begin(true, 0x2000, 3, 0, 0);
  (void)pump(kT0);
  (void)pump(kT0 + kTimeoutMs * kMs);  // abort
  (void)pump(kT0 + kTimeoutMs * kMs);  // retry

  EXPECT_FALSE(sut_.on_response(server(SdoKind::kUploadResponse, 0x2000, 3, 2, 0xCAFE), out_));

  EXPECT_EQ(sut_.result(), SdoResult::kDone);
  EXPECT_EQ(sut_.transfer().value, 0xCAFEU);
}

TEST_F(SdoClientTest, AReadBackMismatchIsTheReadBackKindWithItsValues) {
  sut_.begin(true, 0x1000, 0, 0, 0);
  (void)pump();
  EXPECT_FALSE(sut_.on_response(server(SdoKind::kUploadResponse, 0x1000, 0, 4, 0x00020191), out_));

  sut_.mark_mismatch(0x192, 0xFFFF, "device type");

  EXPECT_TRUE(sut_.failed());
  EXPECT_EQ(sut_.error(), (SdoError{.node = kNode,
                                    .index = 0x1000,
                                    .subindex = 0,
                                    .read = true,
                                    .kind = Kind::kReadBack,
                                    .value = 0x00020191,
                                    .expected = 0x192,
                                    .mask = 0xFFFF}));
  EXPECT_EQ(
      sut_.error_text(nullptr),
      "drive node 2: SDO read 0x1000:00: read back 0x00020191, expected 0x00000192 in the bits "
      "0x0000FFFF (device type)");
}

// ---- segmented upload ---------------------------------------------------------------------------
class SegmentedUploadTest : public SdoClientTest {
 protected:
  /// Begins the upload of 0x1008 and answers the initiate with a segmented one of `announced`.
  void initiate(std::uint32_t announced) {
    sut_.begin(true, 0x1008, 0, 0, 0);
    (void)pump();
    ASSERT_TRUE(sut_.on_response(server(SdoKind::kUploadSegmented, 0x1008, 0, 0, announced), out_));
    SdoSegment req{};
    ASSERT_TRUE(decode_segment_request(out_, req));
    ASSERT_FALSE(req.toggle) << "the first segment request has toggle 0";
  }
};

TEST_F(SegmentedUploadTest, SegmentsAreRequestedWithAlternatingTogglesUntilTheLast) {
  const std::string name = "TAU sim servo, 3 segs";  // 21 bytes
  initiate(static_cast<std::uint32_t>(name.size()));
  bool toggle = false;
  for (std::size_t at = 0; at < 14; at += 7) {
    ASSERT_TRUE(sut_.on_segment(segment(toggle, name.substr(at, 7), false), kT0 + 1 * kMs, out_));
    toggle = !toggle;
    SdoSegment req{};
    ASSERT_TRUE(decode_segment_request(out_, req));
    EXPECT_EQ(req.toggle, toggle);
  }

  EXPECT_FALSE(sut_.on_segment(segment(toggle, name.substr(14), true), kT0 + 2 * kMs, out_));

  EXPECT_EQ(sut_.result(), SdoResult::kDone);
  EXPECT_EQ(sut_.data(), name);
  EXPECT_EQ(sut_.transfer().value, name.size());
}

TEST_F(SegmentedUploadTest, EachSegmentHasItsOwnTimeout) {
  initiate(0);  // size not indicated
  const std::int64_t at = kT0 + 15 * kMs;
  ASSERT_TRUE(sut_.on_segment(segment(false, "abcdefg", false), at, out_));
  EXPECT_FALSE(sut_.pump(at + kTimeoutMs * kMs - 1, out_));
  EXPECT_EQ(request_of(pump(at + kTimeoutMs * kMs)).kind, SdoKind::kAbortByClient);
}

TEST_F(SegmentedUploadTest, TheExpeditedAnswerDoesNotCountWhileSegmentsAreExpected) {
  initiate(10);
  EXPECT_FALSE(sut_.on_response(server(SdoKind::kUploadResponse, 0x1008, 0, 4, 1), out_));
  EXPECT_TRUE(sut_.pending());
  // A server abort does.
  EXPECT_FALSE(
      sut_.on_response(server(SdoKind::kAbortByServer, 0x1008, 0, 0, kSdoAbortGeneral), out_));
  EXPECT_EQ(sut_.error().kind, Kind::kAbort);
  EXPECT_EQ(sut_.error().abort_code, kSdoAbortGeneral);
}

TEST_F(SegmentedUploadTest, AWrongToggleIsAbortedWith05030000) {
  initiate(10);
  ASSERT_TRUE(sut_.on_segment(segment(false, "abcdefg", false), kT0, out_));

  ASSERT_TRUE(sut_.on_segment(segment(false, "hij", true), kT0, out_));  // toggle 0 again

  const Sdo abort = request_of(out_);
  EXPECT_EQ(abort.kind, SdoKind::kAbortByClient);
  EXPECT_EQ(abort.value, kSdoAbortToggle);
  EXPECT_EQ(abort.index, 0x1008);
  EXPECT_EQ(sut_.error(), (SdoError{.node = kNode,
                                    .index = 0x1008,
                                    .subindex = 0,
                                    .read = true,
                                    .kind = Kind::kProtocol,
                                    .abort_code = kSdoAbortToggle}));
  EXPECT_EQ(sut_.error_text(nullptr),
            "drive node 2: SDO read 0x1008:00 aborted with 0x05030000 (toggle bit not altered)");
  EXPECT_FALSE(sut_.on_segment(segment(true, "hij", true), kT0, out_))
      << "over: later segments are stale";
}

TEST_F(SegmentedUploadTest, MoreThanAnnouncedIsAbortedWith05040005) {
  initiate(5);
  ASSERT_TRUE(sut_.on_segment(segment(false, "abcdefg", true), kT0, out_));
  EXPECT_EQ(request_of(out_).value, kSdoAbortOutOfMemory);
  EXPECT_EQ(sut_.error().kind, Kind::kProtocol);
  EXPECT_EQ(sut_.error().abort_code, kSdoAbortOutOfMemory);
}

TEST_F(SegmentedUploadTest, MoreThanTheBufferIsAbortedWith05040005) {
  initiate(0);
  bool toggle = false;
  for (int i = 0; i < 36; ++i) {  // 36 x 7 = 252 bytes fit
    ASSERT_TRUE(sut_.on_segment(segment(toggle, "abcdefg", false), kT0, out_));
    toggle = !toggle;
  }
  ASSERT_TRUE(sut_.on_segment(segment(toggle, "abcdefg", false), kT0, out_));  // 259 > 256
  EXPECT_EQ(request_of(out_).kind, SdoKind::kAbortByClient);
  EXPECT_EQ(sut_.error().abort_code, kSdoAbortOutOfMemory);
}

TEST_F(SegmentedUploadTest, ALastSegmentShortOfTheAnnouncedSizeIsAbortedWith06070010) {
  initiate(12);
  ASSERT_TRUE(sut_.on_segment(segment(false, "abcdefg", false), kT0, out_));
  ASSERT_TRUE(sut_.on_segment(segment(true, "hij", true), kT0, out_));
  EXPECT_EQ(request_of(out_).value, kSdoAbortTypeMismatch);
  EXPECT_EQ(sut_.error().kind, Kind::kProtocol);
  EXPECT_EQ(sut_.error().abort_code, kSdoAbortTypeMismatch);
}

TEST_F(SegmentedUploadTest, ARetryStartsTheUploadFromTheTop) {
  initiate(10);
  ASSERT_TRUE(sut_.on_segment(segment(false, "abcdefg", false), kT0, out_));
  const std::int64_t late = kT0 + kTimeoutMs * kMs;
  EXPECT_EQ(request_of(pump(late)).kind, SdoKind::kAbortByClient);
  const Sdo retry = request_of(pump(late));
  EXPECT_EQ(retry.kind, SdoKind::kUploadRequest);
  EXPECT_EQ(retry.index, 0x1008);

  ASSERT_TRUE(sut_.on_response(server(SdoKind::kUploadSegmented, 0x1008, 0, 0, 3), out_));
  EXPECT_FALSE(sut_.on_segment(segment(false, "xyz", true), late, out_));

  EXPECT_EQ(sut_.data(), "xyz");
}

// ---- segmented download -----------------------------------------------------------------------
TEST_F(SdoClientTest, ALongWriteGoesBySegmentsWithAlternatingToggles) {
  const std::string text = "0123456789";  // 10 bytes: 7 + 3
  ASSERT_TRUE(sut_.begin_bytes(0x2002, 0, text));
  const Sdo initiate = request_of(pump());
  EXPECT_EQ(initiate.kind, SdoKind::kDownloadSegmented);
  EXPECT_EQ(initiate.value, text.size()) << "the size is indicated";

  ASSERT_TRUE(sut_.on_response(server(SdoKind::kDownloadResponse, 0x2002, 0), out_));
  SdoSegment first{};
  ASSERT_TRUE(decode_download_segment(out_, first));
  EXPECT_FALSE(first.toggle);
  EXPECT_FALSE(first.last);
  EXPECT_EQ(std::string(first.data.begin(), first.data.begin() + first.length), "0123456");

  ASSERT_TRUE(sut_.on_download_segment_response(SdoSegment{kNode, false}, kT0, out_));
  SdoSegment second{};
  ASSERT_TRUE(decode_download_segment(out_, second));
  EXPECT_TRUE(second.toggle);
  EXPECT_TRUE(second.last);
  EXPECT_EQ(std::string(second.data.begin(), second.data.begin() + second.length), "789");

  EXPECT_FALSE(sut_.on_download_segment_response(SdoSegment{kNode, true}, kT0, out_));
  EXPECT_EQ(sut_.result(), SdoResult::kDone);
}

TEST_F(SdoClientTest, ADownloadSegmentAnsweredWithTheWrongToggleIsAbortedWith05030000) {
  ASSERT_TRUE(sut_.begin_bytes(0x2002, 0, "0123456789"));
  (void)pump();
  ASSERT_TRUE(sut_.on_response(server(SdoKind::kDownloadResponse, 0x2002, 0), out_));

  ASSERT_TRUE(sut_.on_download_segment_response(SdoSegment{kNode, true}, kT0, out_));

  const Sdo abort = request_of(out_);
  EXPECT_EQ(abort.kind, SdoKind::kAbortByClient);
  EXPECT_EQ(abort.value, kSdoAbortToggle);
  EXPECT_EQ(sut_.error(), (SdoError{.node = kNode,
                                    .index = 0x2002,
                                    .subindex = 0,
                                    .read = false,
                                    .kind = Kind::kProtocol,
                                    .abort_code = kSdoAbortToggle}));
  EXPECT_EQ(sut_.error_text(nullptr),
            "drive node 2: SDO write 0x2002:00 of 10 bytes (segmented) aborted with 0x05030000 "
            "(toggle bit not altered)");
}

TEST_F(SdoClientTest, FourBytesOrFewerGoExpeditedAndNoneOrTooManyAreRefused) {
  ASSERT_TRUE(sut_.begin_bytes(0x2003, 0, "abc"));
  const Sdo req = request_of(pump());
  EXPECT_EQ(req.kind, SdoKind::kDownloadRequest);
  EXPECT_EQ(req.size, 3);
  EXPECT_EQ(req.value, 0x636261U);

  sut_.reset();
  EXPECT_FALSE(sut_.begin_bytes(0x2003, 0, ""));
  EXPECT_FALSE(sut_.begin_bytes(0x2003, 0, std::string(257, 'x')));
  EXPECT_EQ(sut_.result(), SdoResult::kIdle) << "nothing armed";
  EXPECT_TRUE(sut_.begin_bytes(0x2003, 0, std::string(256, 'x')));
}

TEST(SdoNodeName, IsTheNameOfEveryStartUpError) {
  EXPECT_EQ(node_name(7), "drive node 7");
}

}  // namespace
