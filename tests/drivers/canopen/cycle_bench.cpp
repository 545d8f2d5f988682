// Per-cycle cost of the CANopen master for 3 drives in Operation enabled: drain 3 TPDO1s,
// supervise, CiA 402 step, encode 3 RPDO1s + SYNC. The channel is in memory (no syscalls): it
// answers every SYNC with the three TPDO1s a drive would send.
#include <benchmark/benchmark.h>

#include <array>
#include <stdexcept>

#include "tau/canopen/master.hpp"

namespace {

using namespace tau::canopen;

class ReplayChannel final : public Channel {
 public:
  // Boot-up, SDO responses and heartbeats so that start() completes; then TPDO1 per SYNC.
  tau::can::TxStatus send(const can_frame& f) noexcept override {
    const CobId id = classify(f.can_id);
    if (id.function == Function::kNmt && f.data[0] == 0x82) {
      encode(Heartbeat{f.data[1], NmtState::kBootUp}, queue_[count_++ % kCap]);
    } else if (id.function == Function::kSdoRequest) {
      Sdo req{};
      if (decode(f, req)) {
        Sdo r{req.node, req.kind == SdoKind::kUploadRequest ? SdoKind::kUploadResponse : SdoKind::kDownloadResponse,
              req.index, req.subindex, 1, 8};
        encode(r, queue_[count_++ % kCap]);
      }
    } else if (id.function == Function::kRpdo1) {
      Rpdo1 r{};
      if (decode(f, r)) {
        const std::uint16_t cw = r.controlword;
        state_[r.node - 1] = cw == 0x000F ? 0x1237 : cw == 0x0007 ? 0x0233 : cw == 0x0006 ? 0x0231 : 0x0250;
        pos_[r.node - 1] = r.target_position;
      }
    } else if (f.can_id == kCobSync) {
      for (std::uint8_t n = 1; n <= 3; ++n) {
        encode(Tpdo1{n, state_[n - 1], pos_[n - 1]}, queue_[count_++ % kCap]);
      }
      if (++syncs_ % 50 == 0) {
        for (std::uint8_t n = 1; n <= 3; ++n) encode(Heartbeat{n, NmtState::kOperational}, queue_[count_++ % kCap]);
      }
    }
    ++stats_.tx_frames;
    return tau::can::TxStatus::kSent;
  }
  tau::can::RxStatus receive(tau::can::RxFrame& out) noexcept override {
    if (head_ == count_) return tau::can::RxStatus::kNone;
    out.frame = queue_[head_++ % kCap];
    return tau::can::RxStatus::kData;
  }
  bool wait_readable(int) noexcept override { return head_ != count_; }
  const tau::can::EndpointStats& stats() const noexcept override { return stats_; }
  tau::can::ControllerState controller_state() const noexcept override {
    return tau::can::ControllerState::kErrorActive;
  }

 private:
  static constexpr std::size_t kCap = 64;
  std::array<can_frame, kCap> queue_{};
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  std::array<std::uint16_t, 3> state_{0x0250, 0x0250, 0x0250};
  std::array<std::int32_t, 3> pos_{};
  std::uint64_t syncs_ = 0;
  tau::can::EndpointStats stats_{};
};

MasterConfig config() {
  MasterConfig c;
  for (std::uint8_t n = 1; n <= 3; ++n) {
    DriveConfig d;
    d.node_id = n;
    d.tpdo2_every_n_syncs = 0;
    c.drives.push_back(d);
  }
  return c;
}

void BM_MasterCycle3Drives(benchmark::State& state) {
  ReplayChannel channel;
  Master master(config(), channel);
  master.start();
  DriveStates out{};
  std::array<double, kMaxDrives> targets{};  // [rad]
  const double count_rad = 1.0 / DriveConfig{}.scale.counts_per_rad;
  std::int64_t now = 1'000'000'000;
  master.enable_all();
  for (int i = 0; i < 20; ++i) master.cycle(targets, now += 1'000'000, out);
  if (!out.all_enabled) throw std::runtime_error("benchmark set-up: drives not enabled");
  for (auto _ : state) {
    targets[0] += count_rad;
    targets[1] -= count_rad;
    targets[2] += 2 * count_rad;
    master.cycle(targets, now += 1'000'000, out);
    benchmark::DoNotOptimize(out);
  }
  if (out.any_fault || !out.all_enabled) state.SkipWithError("drives left Operation enabled");
}
BENCHMARK(BM_MasterCycle3Drives);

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
      if (decode(f, d) &&
          tau::cia402::decode_power_state(d.statusword) == tau::cia402::PowerState::kOperationEnabled) {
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
