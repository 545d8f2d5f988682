// Fuzz target: the CANopen master's receive path (Master::receive/process) with three simulated
// CiA 402 drives on the in-process bus of the master's unit tests (tests/support/sim_bus.hpp,
// the shared test double). The master is started and enabled, then the input is read as a sequence of
// records, each one of: an arbitrary frame on an arbitrary COB-ID (any function code, node,
// length, 29-bit/RTR/error flag), a TPDO1 with a chosen statusword and position, cycles to run
// (holding or with a chosen target), a request (enable, disable, quick stop, fault reset), a
// change of a simulated drive (reboot, fault, silence, ignore target, TX drops) or a jump in time.
// The drives' own traffic goes on meanwhile. After every cycle it checks:
// - every RPDO1 on the wire moves the target by at most max_target_step_counts from the one
//   before, unless the drive was not enabled before (seed) or it is the actual position;
// - a drive is never reported enabled (operation_enabled, all_enabled) unless its last
//   statusword decodes to Operation enabled (and bit 12 for all_enabled);
// - every frame handed to the master is counted once (frames_received + error_frames), the
//   per-drive malformed counts add up to the bus's, and all counters only grow;
// - positions in radians are finite, fault bits are known ones, any_fault matches the faults.
#include <linux/can.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "fuzz_input.hpp"
#include "support/sim_bus.hpp"
#include "tau/canopen/master.hpp"
#include "tau/canopen/objects.hpp"

namespace {

using namespace tau::canopen;
using tau::fuzz::Input;
using tau::test::SimBus;
using P = tau::cia402::PowerState;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int32_t kStepLimit = 5000;  // max_target_step_counts of the configuration
constexpr std::size_t kDrives = 3;
constexpr int kMaxCycles = 2000;  // per input: keeps every run short
constexpr std::uint32_t kKnownFaults = (1U << 10) - 1;

/// The SimBus behind a Channel that counts what it hands to the master and decodes every RPDO1
/// the master puts on the wire (the default mapping: controlword, target).
class CountingChannel final : public Channel {
 public:
  SimBus bus;
  std::uint64_t delivered = 0;
  struct Rpdo {
    bool seen = false;
    std::uint16_t controlword = 0;
    std::int32_t target = 0;
  };
  std::array<Rpdo, kDrives> rpdo_this_cycle{};

  tau::can::TxStatus send(const can_frame& f) noexcept override {
    const canid_t id = f.can_id & CAN_SFF_MASK;
    if ((f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) == 0 && id > kCobRpdo1Base &&
        id <= kCobRpdo1Base + kDrives) {
      TAU_FUZZ_CHECK(f.len == 6, "RPDO1 has the mapping's 6 bytes");
      Rpdo& r = rpdo_this_cycle[id - kCobRpdo1Base - 1];
      TAU_FUZZ_CHECK(!r.seen, "one RPDO1 per drive and cycle");
      r.seen = true;
      r.controlword = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
      r.target = static_cast<std::int32_t>(static_cast<std::uint32_t>(f.data[2]) |
                                           (static_cast<std::uint32_t>(f.data[3]) << 8) |
                                           (static_cast<std::uint32_t>(f.data[4]) << 16) |
                                           (static_cast<std::uint32_t>(f.data[5]) << 24));
    }
    return bus.send(f);
  }
  tau::can::RxStatus receive(tau::can::RxFrame& out) noexcept override {
    const tau::can::RxStatus s = bus.receive(out);
    if (s == tau::can::RxStatus::kData || s == tau::can::RxStatus::kError) ++delivered;
    return s;
  }
  bool wait_readable(int timeout_ms) noexcept override { return bus.wait_readable(timeout_ms); }
  const tau::can::EndpointStats& stats() const noexcept override { return bus.stats(); }
  tau::can::ControllerState controller_state() const noexcept override {
    return bus.controller_state();
  }
};

MasterConfig config() {
  MasterConfig c;
  c.cycle_period_ns = 1'000'000;
  for (std::uint8_t n = 1; n <= kDrives; ++n) {
    DriveConfig d;
    d.node_id = n;
    c.drives.push_back(d);
  }
  c.boot_timeout_ms = 200;
  c.sdo_timeout_ms = 20;
  c.max_target_step_counts = kStepLimit;
  return c;
}

bool enable_operation(std::uint16_t cw) noexcept {
  return (cw & 0x8FU) == 0x0FU;
}

class Harness {
 public:
  Harness() {
    for (std::uint8_t n = 1; n <= kDrives; ++n) {
      ch_.bus.drives.emplace_back(n, 1000 * n);
      ch_.bus.drives.back().log = false;
    }
    ch_.bus.record = false;
    sut_ = std::make_unique<Master>(config(), ch_);
    sut_->start();
    sut_->enable_all();
    for (int i = 0; i < 20 && !out_.all_enabled; ++i) cycle(hold());
    TAU_FUZZ_CHECK(out_.all_enabled, "the three simulated drives enable");
  }

  void run(Input& in) {
    int cycles = 0;
    while (!in.empty() && cycles < kMaxCycles) {
      switch (in.u8() % 8) {
        case 0:
        case 1:
          inject_frame(in);
          break;
        case 2:
          inject_tpdo1(in);
          break;
        case 3: {
          const int n = 1 + in.u8() % 8;
          const std::uint8_t mode = in.u8();
          std::array<std::int32_t, kDrives> delta{};
          for (auto& d : delta) {
            d = (mode & 1U) != 0 ? static_cast<std::int32_t>(in.u32())
                                 : static_cast<std::int16_t>(in.u16());
          }
          for (int i = 0; i < n; ++i, ++cycles) {
            std::array<double, kMaxDrives> t = hold();
            if ((mode & 2U) != 0) {
              for (std::size_t k = 0; k < kDrives; ++k) {
                const std::int64_t c =
                    static_cast<std::int64_t>(out_.drives[k].position_actual_counts) + delta[k];
                t[k] = to_rad(
                    static_cast<std::int32_t>(std::clamp<std::int64_t>(c, INT32_MIN, INT32_MAX)),
                    sut_->config().drives[k].scale);
              }
            }
            cycle(t);
          }
          break;
        }
        case 4:
          request(in);
          break;
        case 5:
          change_drive(in);
          break;
        case 6:
          now_ += static_cast<std::int64_t>(in.u8()) * kMs;
          break;
        default:
          cycle(hold());
          ++cycles;
          break;
      }
    }
    for (int i = 0; i < 5; ++i) cycle(hold());  // what was injected last is processed too
    if (std::getenv("TAU_FUZZ_VERBOSE") != nullptr) {
      std::fprintf(
          stderr,
          "cycles %llu, enabled %d, rx %llu, malformed %llu, foreign %llu, faults %x %x %x\n",
          static_cast<unsigned long long>(out_.cycle), enabled_cycles_,
          static_cast<unsigned long long>(out_.bus.frames_received),
          static_cast<unsigned long long>(out_.bus.malformed_frames),
          static_cast<unsigned long long>(out_.bus.foreign_frames), out_.drives[0].faults,
          out_.drives[1].faults, out_.drives[2].faults);
    }
  }

 private:
  std::array<double, kMaxDrives> hold() const {
    std::array<double, kMaxDrives> t{};
    for (std::size_t k = 0; k < kDrives; ++k) t[k] = out_.drives[k].position_rad;
    return t;
  }

  void inject_frame(Input& in) {
    can_frame f{};
    const std::uint8_t flags = in.u8();
    if ((flags & 1U) != 0) {
      f.can_id = in.u16() & CAN_SFF_MASK;
    } else {
      // function code << 7 | node, nodes 0..4 (ours are 1..3)
      f.can_id = (static_cast<canid_t>(in.u8() % 16) << 7) | (in.u8() % 5);
    }
    if ((flags & 2U) != 0) f.can_id |= CAN_EFF_FLAG;
    if ((flags & 4U) != 0) f.can_id |= CAN_RTR_FLAG;
    if ((flags & 8U) != 0) f.can_id = CAN_ERR_FLAG | (in.u16() & CAN_ERR_MASK);
    f.len = static_cast<std::uint8_t>(in.u8() % 9);
    in.bytes(f.data, 8);  // bytes past len are junk a driver may leave there
    ch_.bus.inject(f);
  }

  void inject_tpdo1(Input& in) {
    static constexpr std::uint16_t kStatus[] = {0x0000, 0x0040, 0x0021, 0x0023, 0x0027, 0x1027,
                                                0x1037, 0x3037, 0x0007, 0x0008, 0x000F, 0x0637};
    const std::size_t node = 1 + in.u8() % kDrives;
    const std::uint8_t s = in.u8();
    const std::uint16_t sw =
        s < 192 ? static_cast<std::uint16_t>(kStatus[s % std::size(kStatus)] | 0x0210) : in.u16();
    const std::int32_t pos = (s & 1U) != 0 ? static_cast<std::int32_t>(in.u32())
                                           : in.near(out_.drives[node - 1].position_actual_counts);
    can_frame f{};
    f.can_id = kCobTpdo1Base + static_cast<canid_t>(node);
    f.len = 6;
    f.data[0] = static_cast<std::uint8_t>(sw);
    f.data[1] = static_cast<std::uint8_t>(sw >> 8);
    for (int b = 0; b < 4; ++b) {
      f.data[2 + b] = static_cast<std::uint8_t>(static_cast<std::uint32_t>(pos) >> (8 * b));
    }
    ch_.bus.inject(f);
  }

  void request(Input& in) {
    const std::size_t drive = in.u8() % 4;  // 3: all
    const std::uint8_t what = in.u8() % 4;
    for (std::size_t k = 0; k < kDrives; ++k) {
      if (drive != 3 && drive != k) continue;
      switch (what) {
        case 0:
          sut_->request(k, Request::kEnable);
          break;
        case 1:
          sut_->request(k, Request::kDisable);
          break;
        case 2:
          sut_->request(k, Request::kQuickStop);
          break;
        default:
          sut_->fault_reset(k);
          break;
      }
    }
  }

  void change_drive(Input& in) {
    auto& d = ch_.bus.drives[in.u8() % kDrives];
    std::vector<can_frame>& rx = ch_.bus.rx();
    switch (in.u8() % 8) {
      case 0:
        d.reboot(rx);
        break;
      case 1:
        d.fault(in.u16(), rx);
        break;
      case 2:
        d.silent_pdo = !d.silent_pdo;
        break;
      case 3:
        d.ignore_target = !d.ignore_target;
        break;
      case 4:
        d.heartbeat_on = !d.heartbeat_on;
        break;
      case 5:
        d.answers = !d.answers;
        break;
      case 6:
        d.extra_status_bits = static_cast<std::uint16_t>(in.u16() & 0xFF80U);
        break;
      default:
        ch_.bus.drop_tx = !ch_.bus.drop_tx;
        break;
    }
  }

  void cycle(const std::array<double, kMaxDrives>& target) {
    const DriveStates before = out_;
    now_ += kMs;
    ch_.bus.tick(now_);
    ch_.rpdo_this_cycle = {};
    sut_->cycle(target, now_, out_);
    if (out_.all_enabled) ++enabled_cycles_;
    check(before);
  }

  void check(const DriveStates& before) {
    const DriveStates& o = out_;
    TAU_FUZZ_CHECK(o.count == kDrives, "drive count");
    TAU_FUZZ_CHECK(o.cycle == before.cycle + 1, "the cycle counter advances by one per cycle");
    // Every frame counted once.
    TAU_FUZZ_CHECK(o.bus.frames_received + o.bus.error_frames == ch_.delivered,
                   "frames_received + error_frames == frames handed to the master");
    // Monotonic counters.
    TAU_FUZZ_CHECK(o.bus.frames_received >= before.bus.frames_received,
                   "frames_received monotonic");
    TAU_FUZZ_CHECK(o.bus.error_frames >= before.bus.error_frames, "error_frames monotonic");
    TAU_FUZZ_CHECK(o.bus.malformed_frames >= before.bus.malformed_frames,
                   "malformed_frames monotonic");
    TAU_FUZZ_CHECK(o.bus.foreign_frames >= before.bus.foreign_frames, "foreign_frames monotonic");
    TAU_FUZZ_CHECK(o.bus.tx_frames >= before.bus.tx_frames, "tx_frames monotonic");
    TAU_FUZZ_CHECK(o.bus.tx_dropped >= before.bus.tx_dropped, "tx_dropped monotonic");
    std::uint64_t malformed = 0;
    bool any_fault = o.bus.fault;
    bool all_enabled = true;
    for (std::size_t k = 0; k < kDrives; ++k) {
      const DriveState& d = o.drives[k];
      const DriveState& b = before.drives[k];
      malformed += d.malformed_frames;
      TAU_FUZZ_CHECK(d.malformed_frames >= b.malformed_frames, "drive malformed_frames monotonic");
      TAU_FUZZ_CHECK(d.emcy_count >= b.emcy_count, "emcy_count monotonic");
      TAU_FUZZ_CHECK(d.boot_ups >= b.boot_ups, "boot_ups monotonic");
      TAU_FUZZ_CHECK((d.faults & ~kKnownFaults) == 0, "only known fault bits latch");
      TAU_FUZZ_CHECK(std::isfinite(d.position_rad), "position in radians is finite");
      const P power = tau::cia402::decode_power_state(d.statusword);
      if (d.operation_enabled) {
        TAU_FUZZ_CHECK(d.position_valid && power == P::kOperationEnabled,
                       "a drive reported enabled has a statusword saying Operation enabled");
      }
      const bool enabled = d.position_valid && power == P::kOperationEnabled &&
                           (d.statusword & tau::cia402::kSwFollowingTarget) != 0 && d.configured;
      all_enabled = all_enabled && enabled;
      if (d.faults != 0) any_fault = true;
      // The step limit, on the wire.
      const CountingChannel::Rpdo& r = ch_.rpdo_this_cycle[k];
      if (r.seen) {
        if (enable_operation(r.controlword) && last_rpdo_[k].seen &&
            enable_operation(last_rpdo_[k].controlword)) {
          const std::int64_t step = static_cast<std::int64_t>(r.target) - last_rpdo_[k].target;
          TAU_FUZZ_CHECK(
              (step <= kStepLimit && step >= -kStepLimit) || r.target == d.position_actual_counts,
              "the target moves at most max_target_step_counts per cycle (or is the actual "
              "position)");
        }
        last_rpdo_[k] = r;
      }
    }
    TAU_FUZZ_CHECK(malformed == o.bus.malformed_frames,
                   "per-drive malformed counts add up to the bus's");
    TAU_FUZZ_CHECK(o.any_fault == any_fault, "any_fault == a fault latched somewhere");
    if (o.all_enabled) {
      TAU_FUZZ_CHECK(all_enabled, "all_enabled only when every statusword says Operation enabled");
    }
  }

  CountingChannel ch_;
  std::unique_ptr<Master> sut_;
  DriveStates out_{};
  std::array<CountingChannel::Rpdo, kDrives> last_rpdo_{};
  std::int64_t now_ = 1'000 * kMs;
  int enabled_cycles_ = 0;
};

}  // namespace

// NOLINTNEXTLINE(readability-identifier-naming): the name libFuzzer calls
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Input in(data, size);
  Harness h;
  h.run(in);
  return 0;
}
