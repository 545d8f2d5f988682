// Cost of the fake drive's pure state machine per SYNC cycle (RPDO + SYNC + TPDOs out), so the
// in-process fake does not distort timing tests of the master.
#include <benchmark/benchmark.h>

#include <array>

#include "tau/canopen/frames.hpp"
#include "tau/canopen/objects.hpp"
#include "tau/fake/drive.hpp"

namespace {

namespace co = tau::canopen;

void write_sdo(tau::fake::Drive& d, std::uint16_t index, std::uint8_t sub, std::uint8_t size,
               std::uint32_t value, std::int64_t now) {
  can_frame f{};
  co::encode(co::Sdo{d.node_id(), co::SdoKind::kDownloadRequest, index, sub, size, value}, f);
  d.on_frame(f, now);
}

void BM_ThreeDrivesOneCycle(benchmark::State& state) {
  std::array<tau::fake::Drive, 3> drives{tau::fake::Drive{{1}}, tau::fake::Drive{{2}},
                                         tau::fake::Drive{{3}}};
  std::int64_t now = 0;
  can_frame f{};
  for (tau::fake::Drive& d : drives) {
    d.power_on(now);
    write_sdo(d, co::od::kModesOfOperation, 0, 1, 8, now);
    co::encode(co::Nmt{co::NmtCommand::kStart, d.node_id()}, f);
    d.on_frame(f, now);
    for (const std::uint16_t cw : std::array<std::uint16_t, 3>{0x0006, 0x0007, 0x000F}) {
      co::encode(co::Rpdo1{d.node_id(), cw, 0}, f);
      d.on_frame(f, now);
      co::encode(co::Sync{}, f);
      d.on_frame(f, now += 1'000'000);
      while (d.pop_tx(now, f)) {
      }
    }
  }
  can_frame sync{};
  co::encode(co::Sync{}, sync);
  std::int32_t target = 0;
  std::size_t frames = 0;
  for (auto _ : state) {
    target += 100;
    for (tau::fake::Drive& d : drives) {
      co::encode(co::Rpdo1{d.node_id(), 0x000F, target}, f);
      d.on_frame(f, now);
    }
    now += 1'000'000;  // 1 kHz
    for (tau::fake::Drive& d : drives) {
      d.on_frame(sync, now);
      while (d.pop_tx(now, f)) ++frames;
      tau::fake::TargetRecord r{};
      while (d.pop_target_record(r)) {
      }
    }
  }
  benchmark::DoNotOptimize(frames);
  state.counters["frames_out_per_cycle"] =
      benchmark::Counter(static_cast<double>(frames) / static_cast<double>(state.iterations()));
}
BENCHMARK(BM_ThreeDrivesOneCycle);

}  // namespace
