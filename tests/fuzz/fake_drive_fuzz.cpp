// Fuzz target: the fake CiA 402 drive's frame handling (tau::fake::Drive: SDO server, NMT,
// SYNC/PDOs, heartbeat consumer, CiA 402 power state machine) on a simulated clock. The input
// is a sequence of records: an arbitrary frame (any COB-ID, length, flags), an SDO request
// (command specifier, index, subindex, value), an RPDO1 + SYNC (controlword, target), time
// passing (on_tick at its deadlines) or a fault injection. After every record it checks:
// - every SDO request the drive counts is answered by exactly one SDO frame on 0x580 + node
//   (an abort by the client by none), and no SDO frame goes out without a request;
// - everything it sends is a standard data frame of at most 8 bytes on one of its own COB-IDs
//   (but for the 29-bit and RTR frames of the SendMalformed injection);
// - its counters only grow, it drops no frame (TX queue) and its statusword decodes to the
//   power state it reports; TPDOs go out only while Operational.
#include <linux/can.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "fuzz_input.hpp"
#include "tau/canopen/frames.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/fake/drive.hpp"

namespace {

namespace co = tau::canopen;
namespace od = tau::canopen::od;
using tau::fake::Drive;
using tau::fake::DriveSpec;
using tau::fuzz::Input;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint8_t kNode = 3;
constexpr int kMaxRecords = 4000;

// Objects worth writing and reading: the master's configuration and the CiA 402 set.
constexpr std::uint16_t kIndices[] = {od::kDeviceType,
                                      od::kErrorRegister,
                                      0x1003,
                                      0x1005,
                                      od::kCommunicationCyclePeriod,
                                      od::kDeviceName,
                                      od::kHardwareVersion,
                                      od::kSoftwareVersion,
                                      0x1014,
                                      od::kConsumerHeartbeatTime,
                                      od::kProducerHeartbeatTime,
                                      od::kIdentity,
                                      0x1019,
                                      0x1029,
                                      0x1400,
                                      od::kRpdo1Mapping,
                                      0x1800,
                                      0x1801,
                                      od::kTpdo1Mapping,
                                      od::kTpdo2Mapping,
                                      od::kErrorCode,
                                      od::kControlword,
                                      od::kStatusword,
                                      0x605A,
                                      od::kModesOfOperation,
                                      od::kModesOfOperationDisplay,
                                      od::kPositionActual,
                                      0x6065,
                                      0x6066,
                                      od::kVelocityActual,
                                      od::kTargetPosition,
                                      0x607D,
                                      0x60C2,
                                      od::kFollowingErrorActual,
                                      od::kSupportedDriveModes,
                                      0x6007,
                                      0x6077};

class Harness {
 public:
  Harness() : sut_(spec()) { sut_.power_on(now_); }

  void run(Input& in) {
    for (int n = 0; n < kMaxRecords && !in.empty(); ++n) {
      switch (in.u8() % 8) {
        case 0:
        case 1:
          frame(in);
          break;
        case 2:
        case 3:
          sdo(in);
          break;
        case 4:
          rpdo_and_sync(in);
          break;
        case 5:
          advance(static_cast<std::int64_t>(in.u16()) * 10'000);
          break;  // up to 655 ms
        case 6:
          inject(in);
          break;
        default:
          advance(kMs);
          break;
      }
    }
    advance(100 * kMs);
  }

 private:
  static DriveSpec spec() {
    DriveSpec s;
    s.node_id = kNode;
    s.heartbeat_period_ms = 50;
    return s;
  }

  void frame(Input& in) {
    can_frame f{};
    const std::uint8_t flags = in.u8();
    if ((flags & 1U) != 0) {
      f.can_id = in.u16() & CAN_SFF_MASK;
    } else {
      static constexpr std::uint8_t kNodes[] = {0, kNode, kNode, 1, 127};
      f.can_id = (static_cast<canid_t>(in.u8() % 16) << 7) | kNodes[in.u8() % 5];
    }
    if ((flags & 2U) != 0) f.can_id |= CAN_EFF_FLAG;
    if ((flags & 4U) != 0) f.can_id |= CAN_RTR_FLAG;
    if ((flags & 8U) != 0) f.can_id = CAN_ERR_FLAG | (in.u16() & CAN_ERR_MASK);
    f.len = static_cast<std::uint8_t>(in.u8() % 9);
    in.bytes(f.data, 8);
    deliver(f);
  }

  void sdo(Input& in) {
    static constexpr std::uint8_t kCommands[] = {0x40, 0x2F, 0x2B, 0x27, 0x23, 0x22, 0x21,
                                                 0x20, 0x60, 0x70, 0x80, 0xA0, 0xC0};
    const std::uint8_t cs = in.u8();
    can_frame f{};
    f.can_id = co::kCobSdoRequestBase + kNode;
    f.len = static_cast<std::uint8_t>((cs & 0x80U) != 0 ? in.u8() % 9 : 8);
    f.data[0] = cs < 208 ? kCommands[cs % std::size(kCommands)] : in.u8();
    const std::uint8_t pick = in.u8();
    const std::uint16_t index = pick < 224 ? kIndices[pick % std::size(kIndices)] : in.u16();
    f.data[1] = static_cast<std::uint8_t>(index);
    f.data[2] = static_cast<std::uint8_t>(index >> 8);
    f.data[3] = in.u8() % 8 == 0 ? in.u8() : static_cast<std::uint8_t>(in.u8() % 4);
    in.bytes(f.data + 4, 4);
    deliver(f);
  }

  void rpdo_and_sync(Input& in) {
    static constexpr std::uint16_t kControlwords[] = {0x0006, 0x0007, 0x000F, 0x0002,
                                                      0x0000, 0x0080, 0x001F, 0x010F};
    const std::uint8_t c = in.u8();
    const std::uint16_t cw = c < 224 ? kControlwords[c % std::size(kControlwords)] : in.u16();
    const std::uint8_t t = in.u8();
    const std::int32_t target =
        (t & 1U) != 0 ? static_cast<std::int32_t>(in.u32())
                      : in.near(sut_.position_actual_counts());
    can_frame f{};
    f.can_id = co::kCobRpdo1Base + kNode;
    f.len = 6;
    f.data[0] = static_cast<std::uint8_t>(cw);
    f.data[1] = static_cast<std::uint8_t>(cw >> 8);
    for (int b = 0; b < 4; ++b) {
      f.data[2 + b] = static_cast<std::uint8_t>(static_cast<std::uint32_t>(target) >> (8 * b));
    }
    deliver(f);
    advance(kMs);
    can_frame s{};
    s.can_id = co::kCobSync;
    s.len = (t & 2U) != 0 ? 1 : 0;
    s.data[0] = in.u8();
    deliver(s);
  }

  void inject(Input& in) {
    switch (in.u8() % 8) {
      case 0:
        sut_.inject(tau::fake::InjectFault{in.u16(), in.flag()}, now_);
        break;
      case 1:
        sut_.inject(tau::fake::StopHeartbeat{}, now_);
        break;
      case 2:
        sut_.inject(tau::fake::IgnoreTarget{}, now_);
        break;
      case 3:
        sut_.inject(tau::fake::SendMalformed{}, now_);
        malformed_ = true;
        break;
      case 4:
        sut_.inject(tau::fake::DropOut{static_cast<std::uint32_t>(in.u8())}, now_);
        break;
      default:
        sut_.inject(tau::fake::ClearInjections{}, now_);
        malformed_ = false;
        break;
    }
    drain(nullptr);
  }

  /// One frame in, what the drive sends right away out, and the checks.
  void deliver(const can_frame& f) {
    if (verbose_) print("in ", f);
    const tau::fake::DriveCounters before = sut_.counters();
    sut_.on_frame(f, now_);
    int sdo_frames = 0;
    drain(&sdo_frames);
    const tau::fake::DriveCounters& after = sut_.counters();
    const std::uint64_t requests = after.sdo_requests - before.sdo_requests;
    TAU_FUZZ_CHECK(requests <= 1, "one frame is at most one SDO request");
    const bool client_abort = f.len >= 1 && (f.data[0] >> 5) == 4;
    if (requests == 1 && !client_abort && sut_.online()) {
      TAU_FUZZ_CHECK(sdo_frames == 1, "an SDO request gets exactly one response");
    } else if (requests == 0 || client_abort) {
      TAU_FUZZ_CHECK(sdo_frames == 0, "no SDO response without a request");
    }
  }

  void advance(std::int64_t dt_ns) {
    const std::int64_t end = now_ + dt_ns;
    while (now_ < end) {
      const std::int64_t next = sut_.next_deadline_ns();
      now_ = std::min(end, std::max(now_ + 1, std::min(next, now_ + kMs)));
      sut_.on_tick(now_);
      int sdo_frames = 0;
      drain(&sdo_frames);
      TAU_FUZZ_CHECK(sdo_frames == 0, "no SDO response from a timer");
    }
  }

  void drain(int* sdo_frames) {
    can_frame f{};
    while (sut_.pop_tx(now_, f)) {
      if (verbose_) print("out", f);
      TAU_FUZZ_CHECK(f.len <= 8, "at most 8 bytes");
      TAU_FUZZ_CHECK((f.can_id & CAN_ERR_FLAG) == 0, "no error frame");
      if (malformed_ && (f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0) continue;  // injected
      TAU_FUZZ_CHECK((f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) == 0, "standard data frame");
      const co::CobId id = co::classify(f.can_id);
      TAU_FUZZ_CHECK(id.node == kNode, "sent on one of its own COB-IDs");
      if (id.function == co::Function::kSdoResponse && sdo_frames != nullptr) ++*sdo_frames;
      if (id.function == co::Function::kTpdo1 || id.function == co::Function::kTpdo2) {
        TAU_FUZZ_CHECK(sut_.nmt_state() == co::NmtState::kOperational,
                       "TPDOs only while Operational");
      }
    }
    check();
  }

  void check() {
    const tau::fake::DriveCounters& c = sut_.counters();
    TAU_FUZZ_CHECK(c.frames_received >= last_.frames_received && c.syncs >= last_.syncs &&
                       c.sdo_requests >= last_.sdo_requests && c.tpdos_sent >= last_.tpdos_sent &&
                       c.emcys_sent >= last_.emcys_sent && c.boot_ups >= last_.boot_ups &&
                       c.malformed_received >= last_.malformed_received,
                   "counters monotonic");
    TAU_FUZZ_CHECK(c.tx_dropped == 0,
                   "the TX queue never overflows when drained after every frame");
    if (sut_.online()) {
      TAU_FUZZ_CHECK(tau::cia402::decode_power_state(sut_.statusword()) == sut_.power_state(),
                     "the statusword decodes to the power state");
    }
    last_ = c;
  }

  void print(const char* dir, const can_frame& f) const {
    std::fprintf(stderr, "%lld ms %s %03X [%u]", static_cast<long long>(now_ / kMs), dir,
                 static_cast<unsigned>(f.can_id), f.len);
    for (int i = 0; i < f.len && i < 8; ++i) std::fprintf(stderr, " %02X", f.data[i]);
    std::fprintf(stderr, "  nmt %d power %d\n", static_cast<int>(sut_.nmt_state()),
                 static_cast<int>(sut_.power_state()));
  }

  Drive sut_;
  bool verbose_ = std::getenv("TAU_FUZZ_VERBOSE") != nullptr;  ///< print every frame
  std::int64_t now_ = 1'000 * kMs;
  tau::fake::DriveCounters last_{};
  bool malformed_ = false;  ///< SendMalformed is on: 29-bit and RTR frames are sent on purpose
};

}  // namespace

// NOLINTNEXTLINE(readability-identifier-naming): the name libFuzzer calls
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Input in(data, size);
  Harness h;
  h.run(in);
  return 0;
}
