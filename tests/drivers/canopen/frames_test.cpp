// Unit tests of the pure CANopen / CiA 402 codecs against byte layouts from real-bus traces
// (reference §1.6: ros_canopen #259) and the CiA tables.
#include "tau/canopen/frames.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <initializer_list>
#include <random>

namespace {

using namespace tau::canopen;
namespace cia402 = tau::cia402;

can_frame make(canid_t id, std::initializer_list<unsigned> bytes) {
  can_frame f{};
  f.can_id = id;
  f.len = static_cast<__u8>(bytes.size());
  std::size_t i = 0;
  for (unsigned b : bytes) f.data[i++] = static_cast<__u8>(b);
  return f;
}

void expect_bytes(const can_frame& f, canid_t id, std::initializer_list<unsigned> bytes) {
  EXPECT_EQ(f.can_id, id);
  ASSERT_EQ(f.len, bytes.size());
  std::size_t i = 0;
  for (unsigned b : bytes) {
    EXPECT_EQ(f.data[i], b) << "byte " << i;
    ++i;
  }
}

TEST(CobId, PredefinedConnectionSet) {
  EXPECT_EQ(cob_id(Function::kNmt, 5), 0x000U);
  EXPECT_EQ(cob_id(Function::kSync, 5), 0x080U);
  EXPECT_EQ(cob_id(Function::kEmcy, 3), 0x083U);
  EXPECT_EQ(cob_id(Function::kTpdo1, 1), 0x181U);
  EXPECT_EQ(cob_id(Function::kRpdo1, 1), 0x201U);
  EXPECT_EQ(cob_id(Function::kTpdo2, 2), 0x282U);
  EXPECT_EQ(cob_id(Function::kRpdo4, 127), 0x57FU);
  EXPECT_EQ(cob_id(Function::kSdoResponse, 3), 0x583U);
  EXPECT_EQ(cob_id(Function::kSdoRequest, 3), 0x603U);
  EXPECT_EQ(cob_id(Function::kHeartbeat, 127), 0x77FU);
}

TEST(CobId, ClassifyRoundTripsEveryNodeAndFunction) {
  for (Function fn : {Function::kEmcy, Function::kTpdo1, Function::kRpdo1, Function::kTpdo2,
                      Function::kRpdo2, Function::kTpdo3, Function::kRpdo3, Function::kTpdo4,
                      Function::kRpdo4, Function::kSdoResponse, Function::kSdoRequest,
                      Function::kHeartbeat}) {
    for (unsigned node = 1; node <= kMaxNodeId; ++node) {
      const CobId c = classify(cob_id(fn, static_cast<std::uint8_t>(node)));
      ASSERT_EQ(c.function, fn) << to_string(fn) << " node " << node;
      ASSERT_EQ(c.node, node);
    }
  }
  EXPECT_EQ(classify(0x000).function, Function::kNmt);
  EXPECT_EQ(classify(0x080).function, Function::kSync);
  EXPECT_EQ(classify(0x100).function, Function::kTime);
}

TEST(CobId, ClassifyRejectsFlagsAndUnassignedIds) {
  EXPECT_EQ(classify(0x181 | CAN_EFF_FLAG).function, Function::kUnknown);
  EXPECT_EQ(classify(0x181 | CAN_RTR_FLAG).function, Function::kUnknown);
  EXPECT_EQ(classify(0x181 | CAN_ERR_FLAG).function, Function::kUnknown);
  EXPECT_EQ(classify(0x180).function, Function::kUnknown);  // node 0 is not a node
  EXPECT_EQ(classify(0x700).function, Function::kUnknown);
  EXPECT_EQ(classify(0x7E5).function, Function::kUnknown);  // LSS
  EXPECT_EQ(classify(0x050).function, Function::kUnknown);
}

TEST(Nmt, EncodeAndDecode) {
  can_frame f{};
  encode(Nmt{NmtCommand::kResetCommunication, 0}, f);
  expect_bytes(f, 0x000, {0x82, 0x00});  // "000#8200" from ros2_canopen #329
  encode(Nmt{NmtCommand::kStart, 3}, f);
  expect_bytes(f, 0x000, {0x01, 0x03});
  Nmt out{};
  ASSERT_TRUE(decode(f, out));
  EXPECT_EQ(out.command, NmtCommand::kStart);
  EXPECT_EQ(out.node, 3);
}

TEST(Nmt, DecodeRejectsWrongLengthAndUnknownCommand) {
  Nmt out{};
  EXPECT_FALSE(decode(make(0x000, {0x01}), out));
  EXPECT_FALSE(decode(make(0x000, {0x01, 0x01, 0x00}), out));
  EXPECT_FALSE(decode(make(0x000, {0x03, 0x01}), out));
  EXPECT_FALSE(decode(make(0x000, {0x01, 0x80}), out));  // node 128
  EXPECT_FALSE(decode(make(0x001, {0x01, 0x01}), out));
}

TEST(Sync, WithAndWithoutCounter) {
  can_frame f{};
  encode(Sync{}, f);
  expect_bytes(f, 0x080, {});
  encode(Sync{true, 17}, f);
  expect_bytes(f, 0x080, {17});
  Sync out{};
  ASSERT_TRUE(decode(f, out));
  EXPECT_TRUE(out.has_counter);
  EXPECT_EQ(out.counter, 17);
  ASSERT_TRUE(decode(make(0x080, {}), out));
  EXPECT_FALSE(out.has_counter);
  EXPECT_FALSE(decode(make(0x080, {1, 2}), out));
  EXPECT_FALSE(decode(make(0x080 | CAN_RTR_FLAG, {}), out));
}

TEST(Heartbeat, BootUpAndStates) {
  can_frame f{};
  encode(Heartbeat{2, NmtState::kBootUp}, f);
  expect_bytes(f, 0x702, {0x00});
  encode(Heartbeat{1, NmtState::kOperational}, f);
  expect_bytes(f, 0x701, {0x05});  // "Heartbeat 0x701 [05]"
  Heartbeat out{};
  ASSERT_TRUE(decode(make(0x703, {0x7F}), out));
  EXPECT_EQ(out.node, 3);
  EXPECT_EQ(out.state, NmtState::kPreOperational);
  EXPECT_FALSE(decode(make(0x703, {0x05, 0x00}), out));  // DLC != 1 ignored (CANopenNode)
  EXPECT_FALSE(decode(make(0x703, {0x06}), out));
  EXPECT_FALSE(decode(make(0x183, {0x05}), out));
}

TEST(Emcy, EncodeDecodeAndText) {
  Emcy e{};
  e.node = 2;
  e.error_code = kEmcyFollowingError;
  e.error_register = 0x21;
  e.manufacturer = {1, 2, 3, 4, 5};
  can_frame f{};
  encode(e, f);
  expect_bytes(f, 0x082, {0x11, 0x86, 0x21, 1, 2, 3, 4, 5});
  Emcy out{};
  ASSERT_TRUE(decode(f, out));
  EXPECT_EQ(out.node, 2);
  EXPECT_EQ(out.error_code, 0x8611);
  EXPECT_EQ(out.error_register, 0x21);
  EXPECT_EQ(out.manufacturer[4], 5);
  EXPECT_EQ(emcy_code_text(0x8611), "following error");
  EXPECT_EQ(emcy_code_text(0x8130), "life guard or heartbeat error");
  EXPECT_EQ(emcy_code_text(0x2399), "current error");
  EXPECT_EQ(emcy_code_text(0x4321), "temperature error");
  EXPECT_FALSE(emcy_code_text(0xABCD).empty());
  EXPECT_FALSE(decode(make(0x082, {0x11, 0x86, 0x21}), out));  // short EMCY is malformed
  EXPECT_FALSE(decode(make(0x080, {0, 0, 0, 0, 0, 0, 0, 0}), out));  // that is SYNC's ID
}

TEST(Sdo, ExpeditedDownloadMatchesRealTrace) {
  // 603 [8] 2B 17 10 00 E8 03 00 00 writes 0x1017 = 1000 ms (ros_canopen #259).
  can_frame f{};
  encode(Sdo{3, SdoKind::kDownloadRequest, 0x1017, 0, 2, 1000}, f);
  expect_bytes(f, 0x603, {0x2B, 0x17, 0x10, 0x00, 0xE8, 0x03, 0x00, 0x00});
  encode(Sdo{1, SdoKind::kDownloadRequest, 0x6060, 0, 1, 8}, f);
  expect_bytes(f, 0x601, {0x2F, 0x60, 0x60, 0x00, 0x08, 0, 0, 0});
  encode(Sdo{1, SdoKind::kDownloadRequest, 0x1016, 1, 4, 0x007F012C}, f);
  expect_bytes(f, 0x601, {0x23, 0x16, 0x10, 0x01, 0x2C, 0x01, 0x7F, 0x00});
  encode(Sdo{1, SdoKind::kDownloadRequest, 0x2000, 0, 3, 0xFFABCDEF}, f);
  expect_bytes(f, 0x601, {0x27, 0x00, 0x20, 0x00, 0xEF, 0xCD, 0xAB, 0x00});
  Sdo out{};
  ASSERT_TRUE(decode(make(0x583, {0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0}), out));
  EXPECT_EQ(out.kind, SdoKind::kDownloadResponse);
  EXPECT_EQ(out.node, 3);
  EXPECT_EQ(out.index, 0x1017);
  EXPECT_EQ(out.subindex, 0);
}

TEST(Sdo, UploadMatchesRealTrace) {
  can_frame f{};
  encode(Sdo{3, SdoKind::kUploadRequest, 0x6041, 0, 0, 0}, f);
  expect_bytes(f, 0x603, {0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0});
  Sdo out{};
  ASSERT_TRUE(decode(make(0x583, {0x4B, 0x41, 0x60, 0x00, 0x18, 0x02, 0xAA, 0xBB}), out));
  EXPECT_EQ(out.kind, SdoKind::kUploadResponse);
  EXPECT_EQ(out.size, 2);
  EXPECT_EQ(out.value, 0x0218U);  // Fault, junk above the size is masked off
  EXPECT_EQ(cia402::decode_power_state(static_cast<std::uint16_t>(out.value)),
            cia402::PowerState::kFault);
  ASSERT_TRUE(decode(make(0x583, {0x42, 0x64, 0x60, 0x00, 1, 2, 3, 4}), out));  // no size bit
  EXPECT_EQ(out.kind, SdoKind::kUploadResponse);
  EXPECT_EQ(out.size, 4);
  EXPECT_EQ(out.value, 0x04030201U);
  ASSERT_TRUE(decode(make(0x583, {0x41, 0x08, 0x10, 0x00, 20, 0, 0, 0}), out));
  EXPECT_EQ(out.kind, SdoKind::kUploadSegmented);
  EXPECT_EQ(out.value, 20U);
}

TEST(Sdo, EveryKindRoundTrips) {
  std::mt19937 rng(1234);
  for (SdoKind kind : {SdoKind::kDownloadRequest, SdoKind::kDownloadResponse, SdoKind::kDownloadSegmented,
                       SdoKind::kUploadRequest, SdoKind::kUploadResponse, SdoKind::kAbortByClient,
                       SdoKind::kAbortByServer}) {
    for (int i = 0; i < 200; ++i) {
      Sdo in{};
      in.node = static_cast<std::uint8_t>(1 + rng() % 127);
      in.kind = kind;
      in.index = static_cast<std::uint16_t>(rng());
      in.subindex = static_cast<std::uint8_t>(rng());
      const bool sized = kind == SdoKind::kDownloadRequest || kind == SdoKind::kUploadResponse;
      const bool valued = sized || kind == SdoKind::kAbortByClient || kind == SdoKind::kAbortByServer ||
                          kind == SdoKind::kDownloadSegmented;
      in.size = sized ? static_cast<std::uint8_t>(1 + rng() % 4) : 0;
      in.value = valued ? static_cast<std::uint32_t>(rng()) : 0;
      if (sized && in.size < 4) in.value &= (1U << (8 * in.size)) - 1U;
      can_frame f{};
      encode(in, f);
      Sdo out{};
      ASSERT_TRUE(decode(f, out));
      EXPECT_EQ(out.kind, in.kind);
      EXPECT_EQ(out.node, in.node);
      EXPECT_EQ(out.index, in.index);
      EXPECT_EQ(out.subindex, in.subindex);
      EXPECT_EQ(out.size, in.size);
      EXPECT_EQ(out.value, in.value);
    }
  }
}

TEST(Sdo, AbortsAndUnsupportedCommands) {
  can_frame f{};
  encode(Sdo{2, SdoKind::kAbortByServer, 0x2345, 1, 0, kSdoAbortNoObject}, f);
  expect_bytes(f, 0x582, {0x80, 0x45, 0x23, 0x01, 0x00, 0x00, 0x02, 0x06});
  EXPECT_EQ(sdo_abort_text(0x06020000), "object does not exist in the object dictionary");
  EXPECT_EQ(sdo_abort_text(0x08000022),
            "data cannot be transferred or stored because of the present device state");
  EXPECT_EQ(sdo_abort_text(0x12345678), "unknown abort code");
  Sdo out{};
  // Segmented download initiate (0x21, size 10); without the size (0x20) and block upload
  // (0xA0) are not handled.
  ASSERT_TRUE(decode(make(0x602, {0x21, 0x08, 0x10, 0x00, 10, 0, 0, 0}), out));
  EXPECT_EQ(out.kind, SdoKind::kDownloadSegmented);
  EXPECT_EQ(out.index, 0x1008);
  EXPECT_EQ(out.value, 10U);
  ASSERT_TRUE(decode(make(0x602, {0x20, 0x08, 0x10, 0x00, 0, 0, 0, 0}), out));
  EXPECT_EQ(out.kind, SdoKind::kUnsupported);
  ASSERT_TRUE(decode(make(0x602, {0xA0, 0x08, 0x10, 0x00, 0, 0, 0, 0}), out));
  EXPECT_EQ(out.kind, SdoKind::kUnsupported);
  EXPECT_FALSE(decode(make(0x602, {0x40, 0x08, 0x10, 0x00}), out));  // DLC must be 8
  EXPECT_FALSE(decode(make(0x600, {0x40, 0, 0, 0, 0, 0, 0, 0}), out));
}

TEST(Sdo, DownloadSegmentsMatchCia301) {
  can_frame f{};
  SdoSegment seg{3, true};
  seg.length = 3;
  seg.data = {'a', 'b', 'c'};
  seg.last = true;
  encode_download_segment(seg, f);  // ccs 0, t = 1, n = 4 unused bytes, c = 1
  expect_bytes(f, 0x603, {0x19, 'a', 'b', 'c', 0, 0, 0, 0});
  SdoSegment back{};
  ASSERT_TRUE(decode_download_segment(f, back));
  EXPECT_TRUE(back.toggle);
  EXPECT_TRUE(back.last);
  ASSERT_EQ(back.length, 3);
  EXPECT_EQ(back.data[2], 'c');
  EXPECT_FALSE(decode_segment_request(f, back));  // not an upload segment request
  encode_download_segment_response(SdoSegment{3, true}, f);
  expect_bytes(f, 0x583, {0x30, 0, 0, 0, 0, 0, 0, 0});
  ASSERT_TRUE(decode_download_segment_response(f, back));
  EXPECT_TRUE(back.toggle);
  EXPECT_FALSE(decode_segment_response(f, back));  // scs 1 is not an upload segment
  EXPECT_FALSE(decode_download_segment_response(make(0x583, {0x60, 0, 0, 0, 0, 0, 0, 0}), back));
}

TEST(Pdo, DefaultMappingLayouts) {
  can_frame f{};
  encode(Rpdo1{1, cia402::kCmdEnableOperation, 0}, f);
  expect_bytes(f, 0x201, {0x0F, 0x00, 0, 0, 0, 0});
  encode(Rpdo1{2, 0x0006, -2}, f);
  expect_bytes(f, 0x202, {0x06, 0x00, 0xFE, 0xFF, 0xFF, 0xFF});
  encode(Tpdo1{1, 0x1237, -1}, f);
  expect_bytes(f, 0x181, {0x37, 0x12, 0xFF, 0xFF, 0xFF, 0xFF});
  encode(Tpdo2{3, 123456, -789}, f);
  expect_bytes(f, 0x283, {0x40, 0xE2, 0x01, 0x00, 0xEB, 0xFC, 0xFF, 0xFF});
  Tpdo2 t2{};
  ASSERT_TRUE(decode(f, t2));
  EXPECT_EQ(t2.velocity_actual, 123456);
  EXPECT_EQ(t2.following_error_actual, -789);
}

TEST(Pdo, RoundTripExtremesAndRejectWrongLength) {
  for (std::int32_t pos : {INT32_MIN, -1, 0, 1, INT32_MAX}) {
    can_frame f{};
    encode(Tpdo1{7, 0xFFFF, pos}, f);
    Tpdo1 t{};
    ASSERT_TRUE(decode(f, t));
    EXPECT_EQ(t.position_actual, pos);
    EXPECT_EQ(t.statusword, 0xFFFF);
    EXPECT_EQ(t.node, 7);
    encode(Rpdo1{7, 0x8F, pos}, f);
    Rpdo1 r{};
    ASSERT_TRUE(decode(f, r));
    EXPECT_EQ(r.target_position, pos);
    EXPECT_EQ(r.controlword, 0x8F);
  }
  Tpdo1 t{};
  EXPECT_FALSE(decode(make(0x181, {0x37, 0x12, 0, 0, 0}), t));
  EXPECT_FALSE(decode(make(0x181, {0x37, 0x12, 0, 0, 0, 0, 0}), t));
  EXPECT_FALSE(decode(make(0x201, {0x37, 0x12, 0, 0, 0, 0}), t));  // an RPDO, not a TPDO
  Rpdo1 r{};
  EXPECT_FALSE(decode(make(0x181, {0x37, 0x12, 0, 0, 0, 0}), r));
  Tpdo2 t2{};
  EXPECT_FALSE(decode(make(0x281, {0, 0, 0, 0, 0, 0}), t2));
}

TEST(Cia402, StatuswordDecodesEveryStateOfTheTable) {
  using cia402::PowerState;
  EXPECT_EQ(cia402::decode_power_state(0x0000), PowerState::kNotReadyToSwitchOn);
  EXPECT_EQ(cia402::decode_power_state(0x0040), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(cia402::decode_power_state(0x0060), PowerState::kSwitchOnDisabled);  // bit 5 x
  EXPECT_EQ(cia402::decode_power_state(0x0021), PowerState::kReadyToSwitchOn);
  EXPECT_EQ(cia402::decode_power_state(0x0031), PowerState::kReadyToSwitchOn);  // bit 4 ignored
  EXPECT_EQ(cia402::decode_power_state(0x0023), PowerState::kSwitchedOn);
  EXPECT_EQ(cia402::decode_power_state(0x0027), PowerState::kOperationEnabled);
  EXPECT_EQ(cia402::decode_power_state(0x0237), PowerState::kOperationEnabled);
  EXPECT_EQ(cia402::decode_power_state(0x1237), PowerState::kOperationEnabled);
  EXPECT_EQ(cia402::decode_power_state(0x0007), PowerState::kQuickStopActive);
  EXPECT_EQ(cia402::decode_power_state(0x000F), PowerState::kFaultReactionActive);
  EXPECT_EQ(cia402::decode_power_state(0x002F), PowerState::kFaultReactionActive);
  EXPECT_EQ(cia402::decode_power_state(0x0008), PowerState::kFault);
  EXPECT_EQ(cia402::decode_power_state(0x0218), PowerState::kFault);
  EXPECT_EQ(cia402::decode_power_state(0x0001), PowerState::kUnknown);  // 0x21 without bit 5
  EXPECT_EQ(cia402::decode_power_state(0x0048), PowerState::kUnknown);
}

TEST(Cia402, CanonicalStatuswordsDecodeBack) {
  using cia402::PowerState;
  for (PowerState s : {PowerState::kNotReadyToSwitchOn, PowerState::kSwitchOnDisabled,
                       PowerState::kReadyToSwitchOn, PowerState::kSwitchedOn,
                       PowerState::kOperationEnabled, PowerState::kQuickStopActive,
                       PowerState::kFaultReactionActive, PowerState::kFault}) {
    EXPECT_EQ(cia402::decode_power_state(cia402::statusword_bits(s)), s) << cia402::to_string(s);
    EXPECT_EQ(cia402::decode_power_state(cia402::statusword_bits(s) | cia402::kSwVoltageEnabled |
                                         cia402::kSwRemote | cia402::kSwFollowingTarget),
              s);
  }
}

TEST(Cia402, ControlwordCommandsAndFaultResetEdge) {
  using cia402::Command;
  EXPECT_EQ(cia402::decode_command(cia402::kCmdShutdown), Command::kShutdown);
  EXPECT_EQ(cia402::decode_command(0x000E), Command::kShutdown);  // bit 3 is x for shutdown
  EXPECT_EQ(cia402::decode_command(cia402::kCmdSwitchOn), Command::kSwitchOn);
  EXPECT_EQ(cia402::decode_command(cia402::kCmdEnableOperation), Command::kEnableOperation);
  EXPECT_EQ(cia402::decode_command(cia402::kCmdDisableVoltage), Command::kDisableVoltage);
  EXPECT_EQ(cia402::decode_command(0x000D), Command::kDisableVoltage);
  EXPECT_EQ(cia402::decode_command(cia402::kCmdQuickStop), Command::kQuickStop);
  EXPECT_EQ(cia402::decode_command(0x000B), Command::kQuickStop);
  EXPECT_TRUE(cia402::fault_reset_edge(0x0000, 0x0080));
  EXPECT_TRUE(cia402::fault_reset_edge(0x000F, 0x008F));
  EXPECT_FALSE(cia402::fault_reset_edge(0x0080, 0x0080));  // held high: no edge
  EXPECT_FALSE(cia402::fault_reset_edge(0x0080, 0x0000));
}

}  // namespace
