// Per-cycle cost of the CANopen master for 3 drives in Operation enabled: drain 3 TPDO1s (and
// the drives' heartbeats), supervise, CiA 402 step, encode 3 RPDO1s + SYNC (and the master
// heartbeat when due). No syscalls, no allocation (counted: an allocation fails the benchmark).
//
// The drives are the unit tests' simulated ones (tests/support/sim_bus.hpp), so start-up runs
// the master's real identity and configuration checks against the same double as its tests.
// BM_MasterCycle3Drives then measures the master alone: the drives' answers to one period of
// a back-and-forth motion are recorded once and replayed (TapeChannel), since the simulation
// costs several times what the master does. BM_MasterCycle3DrivesLiveSim runs the same cycle
// with the simulated drives answering live (master + simulation: what the unit tests run).
#include <benchmark/benchmark.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <stdexcept>

#include "support/alloc_counter.hpp"
#include "support/sim_bus.hpp"
#include "tau/canopen/master.hpp"
#include "tau/canopen/units.hpp"

namespace {

using namespace tau::canopen;
using tau::test::SimBus;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::size_t kDrives = 3;
// One period of the motion: each drive steps away for half of it and back for the other half.
// A multiple of the drives' heartbeat period (50 ms at 1 ms cycles), so the tape loops with
// the heartbeats in phase.
constexpr std::size_t kPeriod = 100;
constexpr std::array<std::int32_t, kDrives> kStepCounts{1, -1, 2};  // per cycle, outbound

/// The channel of BM_MasterCycle3Drives: first the live SimBus (start-up, enable, one recorded
/// period of the motion), then the recording replayed cycle by cycle, frames sent only counted.
class TapeChannel final : public Channel {
 public:
  explicit TapeChannel(SimBus& bus) : bus_(bus) {}

  /// From now on, what the master receives from the live bus is recorded.
  void record() noexcept {
    recording_ = true;
    size_ = 0;
    cycles_ = 0;
  }
  /// Before each cycle. Recording: the cycle's frames begin here. Replaying: the cycle receives
  /// the next recorded cycle's frames (after the last, the first again).
  void next_cycle() noexcept {
    if (recording_) {
      if (cycles_ < kPeriod) starts_[cycles_] = size_;
      ++cycles_;
    } else if (replaying_) {
      cycle_ = cycle_ + 1 == cycles_ ? 0 : cycle_ + 1;
      at_ = starts_[cycle_];
    }
  }
  /// Ends the recording; the next next_cycle() replays the tape's first cycle.
  void replay() {
    if (!recording_ || overflow_ || cycles_ == 0 || cycles_ > kPeriod) {
      throw std::runtime_error("benchmark set-up: the recording is not one period of the motion");
    }
    recording_ = false;
    starts_[cycles_] = size_;
    replaying_ = true;
    cycle_ = cycles_ - 1;
  }
  [[nodiscard]] std::size_t recorded_cycles() const noexcept { return cycles_; }
  [[nodiscard]] std::size_t recorded_frames() const noexcept { return size_; }

  tau::can::TxStatus send(const can_frame& f) noexcept override {
    ++stats_.tx_frames;
    return replaying_ ? tau::can::TxStatus::kSent : bus_.send(f);
  }
  tau::can::RxStatus receive(tau::can::RxFrame& out) noexcept override {
    if (replaying_) {
      if (at_ == starts_[cycle_ + 1]) return tau::can::RxStatus::kNone;
      out.frame = frames_[at_++];
      out.timestamp_ns = 0;
      return tau::can::RxStatus::kData;
    }
    const tau::can::RxStatus s = bus_.receive(out);
    if (recording_ && s != tau::can::RxStatus::kNone) {
      if (s != tau::can::RxStatus::kData || size_ == frames_.size()) {
        overflow_ = true;  // (no error frames in this scenario)
      } else {
        frames_[size_++] = out.frame;
      }
    }
    return s;
  }
  bool wait_readable(int timeout_ms) noexcept override {
    return replaying_ ? at_ != starts_[cycle_ + 1] : bus_.wait_readable(timeout_ms);
  }
  [[nodiscard]] const tau::can::EndpointStats& stats() const noexcept override { return stats_; }
  [[nodiscard]] tau::can::ControllerState controller_state() const noexcept override {
    return replaying_ ? tau::can::ControllerState::kErrorActive : bus_.controller_state();
  }

 private:
  SimBus& bus_;
  bool recording_ = false;
  bool replaying_ = false;
  bool overflow_ = false;
  std::array<can_frame, 8 * kPeriod> frames_{};
  std::array<std::size_t, kPeriod + 1> starts_{};  ///< cycle c's frames: [starts_[c], starts_[c+1])
  std::size_t size_ = 0;
  std::size_t cycles_ = 0;
  std::size_t cycle_ = 0;
  std::size_t at_ = 0;
  tau::can::EndpointStats stats_{};
};

MasterConfig config() {
  MasterConfig c;
  c.cycle_period_ns = kMs;
  for (std::uint8_t n = 1; n <= kDrives; ++n) {
    DriveConfig d;
    d.node_id = n;
    d.tpdo2_every_n_syncs = 0;
    c.drives.push_back(d);
  }
  return c;
}

/// The drives' targets [rad] at each cycle of the motion's period (exact in counts).
class Motion {
 public:
  explicit Motion(const MasterConfig& c) {
    for (std::size_t phase = 0; phase < kPeriod; ++phase) {
      const auto out = static_cast<std::int32_t>(phase < kPeriod / 2 ? phase : kPeriod - phase);
      for (std::size_t k = 0; k < kDrives; ++k) {
        targets_[phase][k] = to_rad(kStepCounts[k] * out, c.drives[k].scale);
      }
    }
  }
  [[nodiscard]] const std::array<double, kMaxDrives>& at(std::uint64_t cycle) const noexcept {
    return targets_[cycle % kPeriod];
  }

 private:
  std::array<std::array<double, kMaxDrives>, kPeriod> targets_{};
};

/// The master (on `bus` or on a channel over it) started and enabled, then one period of the
/// motion run; the bus and its drives stop logging (which allocates).
void start_and_enable(SimBus& bus, Master& master, const Motion& motion, std::int64_t& now,
                      std::uint64_t& cycle, DriveStates& out) {
  master.start();
  master.enable_all();
  const std::array<double, kMaxDrives> hold{};
  for (int i = 0; i < 50 && !out.all_enabled; ++i) {
    bus.tick(now += kMs);
    master.cycle(hold, now, out);
  }
  if (!out.all_enabled) throw std::runtime_error("benchmark set-up: the drives did not enable");
  bus.record = false;
  for (tau::test::SimDrive& d : bus.drives) d.log = false;
  for (std::size_t i = 0; i < kPeriod; ++i) {
    bus.tick(now += kMs);
    master.cycle(motion.at(cycle++), now, out);
  }
}

/// After the measured cycles: the drives still enabled, without fault, each at the target sent
/// the cycle before (the tape, replayed, stayed in step with the master); no allocation.
void check(benchmark::State& state, const Master& master, const Motion& motion,
           const DriveStates& out, std::uint64_t cycle, std::size_t allocations) {
  if (allocations != 0) {
    state.SkipWithError("the measured cycles allocated");
    return;
  }
  if (out.any_fault || !out.all_enabled) {
    state.SkipWithError("the drives left Operation enabled");
    return;
  }
  const std::array<double, kMaxDrives>& previous = motion.at(cycle - 2);
  for (std::size_t k = 0; k < kDrives; ++k) {
    if (out.drives[k].position_actual_counts !=
        to_counts(previous[k], master.config().drives[k].scale)) {
      state.SkipWithError("a drive's position is not the target sent the cycle before");
      return;
    }
  }
}

SimBus three_drives() {
  SimBus bus;
  for (std::uint8_t n = 1; n <= kDrives; ++n) bus.drives.emplace_back(n, 0);
  return bus;
}

void BM_MasterCycle3Drives(benchmark::State& state) {
  SimBus bus = three_drives();
  TapeChannel tape(bus);
  Master master(config(), tape);
  const Motion motion(master.config());
  DriveStates out{};
  std::int64_t now = 1'000 * kMs;
  std::uint64_t cycle = 0;
  start_and_enable(bus, master, motion, now, cycle, out);
  // One period of the motion recorded, live; then replayed (the motion and the heartbeats go on
  // in phase: the cycle after the recording is the period's first again).
  tape.record();
  for (std::size_t i = 0; i < kPeriod; ++i) {
    bus.tick(now += kMs);
    tape.next_cycle();
    master.cycle(motion.at(cycle++), now, out);
  }
  tape.replay();
  std::size_t allocations = 0;
  {
    tau::test::AllocationCounter counter;
    for (auto _ : state) {
      tape.next_cycle();
      master.cycle(motion.at(cycle++), now += kMs, out);
      benchmark::DoNotOptimize(out);
    }
    allocations = counter.count();
  }
  state.counters["tape_frames"] = static_cast<double>(tape.recorded_frames());
  check(state, master, motion, out, cycle, allocations);
}
BENCHMARK(BM_MasterCycle3Drives);

void BM_MasterCycle3DrivesLiveSim(benchmark::State& state) {
  SimBus bus = three_drives();
  Master master(config(), bus);
  const Motion motion(master.config());
  DriveStates out{};
  std::int64_t now = 1'000 * kMs;
  std::uint64_t cycle = 0;
  start_and_enable(bus, master, motion, now, cycle, out);
  std::size_t allocations = 0;
  {
    tau::test::AllocationCounter counter;
    for (auto _ : state) {
      bus.tick(now += kMs);
      master.cycle(motion.at(cycle++), now, out);
      benchmark::DoNotOptimize(out);
    }
    allocations = counter.count();
  }
  check(state, master, motion, out, cycle, allocations);
}
BENCHMARK(BM_MasterCycle3DrivesLiveSim);

// The pure codec part alone: 3 TPDO1 decodes + 3 RPDO1 encodes + 1 SYNC encode.
void BM_Codec3Drives(benchmark::State& state) {
  std::array<can_frame, 3> tpdo{};
  for (std::uint8_t n = 1; n <= 3; ++n) encode(Tpdo1{n, 0x1237, 1000 * n}, tpdo[n - 1]);
  std::array<can_frame, 4> tx{};
  std::int32_t t = 0;
  for (auto _ : state) {
    std::int32_t sum = 0;
    for (const can_frame& f : tpdo) {
      Tpdo1 d{};
      if (decode(f, d) && tau::cia402::decode_power_state(d.statusword) ==
                              tau::cia402::PowerState::kOperationEnabled) {
        sum += d.position_actual;
      }
    }
    ++t;
    for (std::uint8_t n = 1; n <= 3; ++n) encode(Rpdo1{n, 0x000F, t + sum}, tx[n - 1]);
    encode(Sync{}, tx[3]);
    benchmark::DoNotOptimize(tx);
  }
}
BENCHMARK(BM_Codec3Drives);

}  // namespace
