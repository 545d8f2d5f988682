// Over vcan: time from the SYNC on the bus to the last of the three TPDO1s answering it, with
// the fake drives (in-process, their own thread and socket) and the master. Both ends are kernel
// receive timestamps (SO_TIMESTAMPNS): the SYNC as seen by a sniffer socket, the TPDO1s as seen
// by the master's socket. Needs a vcan interface: without one, the binary re-runs itself
// through tools/vcan-run (User-Mode Linux here), so tools/run-benchmarks can run it as is.
#include <benchmark/benchmark.h>
#include <net/if.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "support/benchmark_smoke.hpp"
#include "tau/can/socketcan.hpp"
#include "tau/canopen/master.hpp"
#include "tau/fake/runner.hpp"

#ifndef TAU_VCAN_RUN
#error "TAU_VCAN_RUN must name tools/vcan-run"
#endif

namespace {

using namespace tau::canopen;

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[i];
}

void BM_SyncToLastTpdo(benchmark::State& state) {
  const std::string iface = "vcan0";
  tau::fake::RunnerOptions options;
  tau::fake::DriveRunner fake(iface, {1, 2, 3}, options);
  fake.start();
  MasterConfig c;
  c.cycle_period_ns = 2'000'000;
  for (std::uint8_t n = 1; n <= 3; ++n) {
    DriveConfig d;
    d.node_id = n;
    d.tpdo2_every_n_syncs = 0;
    d.heartbeat_timeout_ms = 1000;
    c.drives.push_back(d);
  }
  c.drive_consumer_timeout_ms = 2000;
  c.drive_sync_supervision = false;
  EndpointChannel channel(Master::endpoint_config(c, iface));
  Master master(c, channel);
  master.start();
  tau::can::EndpointConfig sniff_config;
  sniff_config.interface = iface;
  sniff_config.filters = {tau::can::exact_sff(kCobSync)};
  tau::can::Endpoint sniffer(sniff_config);

  DriveStates out{};
  std::array<double, kMaxDrives> targets{};  // [rad]
  master.enable_all();
  for (int i = 0; i < 200 && !out.all_enabled; ++i) {
    master.cycle(targets, out);
    for (std::size_t k = 0; k < 3; ++k) {
      if (!out.drives[k].operation_enabled) targets[k] = out.drives[k].position_rad;
    }
    usleep(2000);
  }
  if (!out.all_enabled) {
    state.SkipWithError("drives did not reach Operation enabled");
    return;
  }
  std::vector<double> kernel_us;
  std::vector<double> user_us;
  std::uint64_t lost = 0;
  for (auto _ : state) {
    tau::can::RxFrame rx{};
    while (sniffer.receive(rx) != tau::can::RxStatus::kNone) {
    }
    master.receive(mono_ns());
    master.snapshot(out);
    const std::array<std::int64_t, 3> before{out.drives[0].tpdo1_timestamp_ns, out.drives[1].tpdo1_timestamp_ns,
                                            out.drives[2].tpdo1_timestamp_ns};
    const std::int64_t t0 = mono_ns();
    master.send(targets, t0);  // RPDO1 x3, then SYNC
    bool all = false;
    while (!all && mono_ns() - t0 < 50'000'000) {
      channel.wait_readable(5);
      master.receive(mono_ns());
      master.snapshot(out);
      all = true;
      for (std::size_t k = 0; k < 3; ++k) all = all && out.drives[k].tpdo1_timestamp_ns != before[k];
    }
    const std::int64_t t1 = mono_ns();
    std::int64_t sync_ts = 0;
    while (sniffer.receive(rx) == tau::can::RxStatus::kData) sync_ts = rx.timestamp_ns;
    if (!all || sync_ts == 0) {
      ++lost;
      state.SetIterationTime(0.05);
      continue;
    }
    const std::int64_t last = std::max({out.drives[0].tpdo1_timestamp_ns, out.drives[1].tpdo1_timestamp_ns,
                                        out.drives[2].tpdo1_timestamp_ns});
    const double us = static_cast<double>(last - sync_ts) / 1e3;
    kernel_us.push_back(us);
    user_us.push_back(static_cast<double>(t1 - t0) / 1e3);
    state.SetIterationTime(us / 1e6);
    usleep(1000);
  }
  fake.stop();
  if (kernel_us.empty()) {
    state.SkipWithError("no complete SYNC/TPDO round");
    return;
  }
  state.counters["median_us"] = percentile(kernel_us, 0.5);
  state.counters["p99_us"] = percentile(kernel_us, 0.99);
  state.counters["max_us"] = percentile(kernel_us, 1.0);
  state.counters["user_median_us"] = percentile(user_us, 0.5);
  state.counters["user_max_us"] = percentile(user_us, 1.0);
  state.counters["lost"] = static_cast<double>(lost);
}
BENCHMARK(BM_SyncToLastTpdo)
    ->UseManualTime()
    ->Iterations(tau::test::smoke_iterations(2000))
    ->Unit(benchmark::kMicrosecond);

// The floor of the same path: a bare responder thread (one raw socket, poll, three frames back
// per SYNC) instead of the fake drives, timed the same way. Separates the platform (vcan, the
// host or User-Mode Linux scheduler) from the fake drive's own processing.
void BM_SyncToEchoFloor(benchmark::State& state) {
  const std::string iface = "vcan0";
  tau::can::EndpointConfig rc;
  rc.interface = iface;
  rc.filters = {tau::can::exact_sff(kCobSync)};
  tau::can::Endpoint responder(rc);
  tau::can::EndpointConfig mc;
  mc.interface = iface;
  mc.filters = {tau::can::exact_sff(0x181), tau::can::exact_sff(0x182), tau::can::exact_sff(0x183)};
  tau::can::Endpoint master(mc);
  tau::can::EndpointConfig sc;
  sc.interface = iface;
  sc.filters = {tau::can::exact_sff(kCobSync)};
  tau::can::Endpoint sniffer(sc);
  std::atomic<bool> stop{false};
  std::thread echo([&] {
    tau::can::RxFrame rx{};
    while (!stop.load()) {
      if (!responder.wait_readable(20)) continue;
      while (responder.receive(rx) == tau::can::RxStatus::kData) {
        for (std::uint8_t n = 1; n <= 3; ++n) {
          can_frame f{};
          encode(Tpdo1{n, 0x1237, 0}, f);
          responder.send(f);
        }
      }
    }
  });
  std::vector<double> kernel_us;
  std::uint64_t lost = 0;
  for (auto _ : state) {
    tau::can::RxFrame rx{};
    can_frame sync{};
    encode(Sync{}, sync);
    const std::int64_t t0 = mono_ns();
    master.send(sync);
    int got = 0;
    std::int64_t last = 0;
    while (got < 3 && mono_ns() - t0 < 50'000'000) {
      master.wait_readable(5);
      while (master.receive(rx) == tau::can::RxStatus::kData) {
        ++got;
        last = rx.timestamp_ns;
      }
    }
    std::int64_t sync_ts = 0;
    while (sniffer.receive(rx) == tau::can::RxStatus::kData) sync_ts = rx.timestamp_ns;
    if (got < 3 || sync_ts == 0) {
      ++lost;
      state.SetIterationTime(0.05);
      continue;
    }
    const double us = static_cast<double>(last - sync_ts) / 1e3;
    kernel_us.push_back(us);
    state.SetIterationTime(us / 1e6);
    usleep(1000);
  }
  stop.store(true);
  echo.join();
  if (kernel_us.empty()) {
    state.SkipWithError("no complete SYNC/echo round");
    return;
  }
  state.counters["median_us"] = percentile(kernel_us, 0.5);
  state.counters["p99_us"] = percentile(kernel_us, 0.99);
  state.counters["max_us"] = percentile(kernel_us, 1.0);
  state.counters["lost"] = static_cast<double>(lost);
}
BENCHMARK(BM_SyncToEchoFloor)
    ->UseManualTime()
    ->Iterations(tau::test::smoke_iterations(2000))
    ->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  if (::if_nametoindex("vcan0") == 0) {
    if (std::getenv("TAU_VCAN_INSIDE") != nullptr) {
      std::fprintf(stderr, "sync_latency_bench: no vcan0 even inside tools/vcan-run\n");
      return 125;
    }
    // Re-run through the harness, which creates vcan0 (host namespace or User-Mode Linux).
    ::setenv("TAU_VCAN_INSIDE", "1", 1);
    std::vector<char*> args{const_cast<char*>(TAU_VCAN_RUN), const_cast<char*>("-t"), const_cast<char*>("300"),
                            const_cast<char*>("--")};
    char self[4096];
    const ssize_t n = ::readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0) return 125;
    self[n] = '\0';
    args.push_back(self);
    for (int i = 1; i < argc; ++i) args.push_back(argv[i]);
    args.push_back(nullptr);
    ::execv(TAU_VCAN_RUN, args.data());
    std::perror("sync_latency_bench: exec tools/vcan-run");
    return 125;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
