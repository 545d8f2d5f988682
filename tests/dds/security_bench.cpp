// The cost of DDS Security on the state topic, without and with it side by side: the robot's
// RobotEndpoint here, a cell (CellEndpoint) in dds_security_peer, over Cyclone on loopback
// (unicast; CYCLONEDDS_URI defaults to tests/dds/cyclonedds-loopback.xml). The peer is another
// process because Cyclone delivers within a process without the network, and so without the
// crypto.
//
//   BM_StateRoundTrip   one state out, the cell's answering setpoint back: a round trip per
//                       iteration (p50/p99 as counters). One way is about half of it.
//   BM_StateThroughput  1000 states back to back, then one the cell answers: states written
//                       per second, and delivered/s the ones the cell's reader got (KEEP_LAST 1:
//                       it may skip samples, as a cell does that reads the latest state)
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "peer_process.hpp"
#include "support/benchmark_smoke.hpp"
#include "tau-cell/endpoint.hpp"
#include "tau/dds/dds.hpp"

#ifndef TAU_DDS_PEER
#error "TAU_DDS_PEER must name the dds_security_peer binary"
#endif
#ifndef TAU_DDS_CERTS
#error "TAU_DDS_CERTS must name tools/dds-certs"
#endif
#ifndef TAU_DDS_LOOPBACK_URI
#error "TAU_DDS_LOOPBACK_URI must name the loopback Cyclone configuration"
#endif

namespace {

using Clock = std::chrono::steady_clock;
using tau::test::PeerProcess;

// The certificates of one benchmark run (made once, removed at exit).
const std::string& cert_dir() {
  static const std::string kDir = [] {
    std::string templ = "/tmp/tau-dds-bench.XXXXXX";
    if (::mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    const std::string cmd =
        std::string(TAU_DDS_CERTS) + " --prefix taubench " + templ + "/cell >/dev/null";
    if (std::system(cmd.c_str()) != 0) throw std::runtime_error("tools/dds-certs failed");
    std::atexit(
        [] { std::filesystem::remove_all(std::filesystem::path(cert_dir()).parent_path()); });
    return templ + "/cell";
  }();
  return kDir;
}

// A robot endpoint and an echoing cell process, matched.
struct Link {
  explicit Link(bool secure) {
    tau::dds::BridgeConfig c;
    c.topic_prefix = "taubench";
    std::vector<std::string> args{"--prefix", c.topic_prefix, "--timeout-ms", "15000"};
    if (secure) {
      c.security = {true, cert_dir(), "controller"};
      args.insert(args.end(), {"--security", cert_dir(), "--identity", "cell"});
    }
    args.emplace_back("echo");
    robot = std::make_unique<tau::dds::RobotEndpoint>(c);
    peer = std::make_unique<PeerProcess>(TAU_DDS_PEER, args);
    const auto line = peer->readline(20000);
    if (line != "matched 1") throw std::runtime_error("the cell did not match the robot");
    // Until the cell's setpoint writer has matched too, an answer may be lost: warm up.
    const auto until = Clock::now() + std::chrono::seconds(15);
    while (!round_trip(200)) {
      if (Clock::now() > until) throw std::runtime_error("no answer from the cell");
    }
  }
  ~Link() {
    tau_msg_RobotState s = sample;
    s.mode = tau::test::kQuitMode;
    robot->publish_state(s);
    (void)peer->wait_exit(3000);
  }
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  void publish(std::int32_t mode) {
    sample.cycle = ++cycle;
    sample.stamp_ns = Clock::now().time_since_epoch().count();
    sample.mode = mode;
    robot->publish_state(sample);
  }
  // The answer to the state of `cycle`: the states the cell has received so far.
  std::optional<double> answer(int timeout_ms) {
    const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
    tau_msg_Setpoint sp{};
    for (;;) {
      while (robot->take_setpoint(sp)) {
        if (sp.t_s == static_cast<double>(cycle)) return sp.target_m[0];
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return std::nullopt;
      robot->wait(static_cast<int>(left));
    }
  }
  std::optional<double> round_trip(int timeout_ms) {
    publish(tau::test::kEchoMode);
    return answer(timeout_ms);
  }

  std::unique_ptr<tau::dds::RobotEndpoint> robot;
  std::unique_ptr<PeerProcess> peer;
  tau_msg_RobotState sample{};
  std::uint64_t cycle = 0;
};

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::lround(p * static_cast<double>(v.size() - 1)))];
}

void BM_StateRoundTrip(benchmark::State& state) {  // NOLINT(readability-identifier-naming)
  Link link(state.range(0) != 0);
  std::vector<double> us;
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores)
    const auto t0 = Clock::now();
    if (!link.round_trip(2000)) {
      state.SkipWithError("a state was not answered within 2 s");
      return;
    }
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(s);
    us.push_back(s * 1e6);
  }
  state.counters["p50_us"] = percentile(us, 0.5);
  state.counters["p99_us"] = percentile(us, 0.99);
  state.counters["max_us"] = percentile(us, 1.0);
  state.SetLabel(state.range(0) != 0 ? "DDS Security" : "no security");
}

void BM_StateThroughput(benchmark::State& state) {  // NOLINT(readability-identifier-naming)
  constexpr int kBatch = 1000;
  Link link(state.range(0) != 0);
  double delivered = 0;
  double seconds = 0;
  double last = link.round_trip(2000).value_or(0.0);
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores)
    const auto t0 = Clock::now();
    for (int i = 0; i < kBatch; ++i) link.publish(tau_msg_MODE_HOLDING);
    const auto got = link.round_trip(5000);
    if (!got) {
      state.SkipWithError("the batch's last state was not answered within 5 s");
      return;
    }
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(s);
    seconds += s;
    delivered += *got - last;
    last = *got;
  }
  const double written = static_cast<double>(state.iterations()) * (kBatch + 1);
  state.counters["written_per_s"] = written / seconds;
  state.counters["delivered_per_s"] = delivered / seconds;
  state.SetLabel(state.range(0) != 0 ? "DDS Security" : "no security");
}

BENCHMARK(BM_StateRoundTrip)
    ->ArgName("secure")
    ->Arg(0)
    ->Arg(1)
    ->Iterations(tau::test::smoke_iterations(3000))
    ->UseManualTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StateThroughput)
    ->ArgName("secure")
    ->Arg(0)
    ->Arg(1)
    ->Iterations(tau::test::smoke_iterations(30))
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);

// Loopback unless the caller chose a configuration.
const int kLoopback = [] { return ::setenv("CYCLONEDDS_URI", TAU_DDS_LOOPBACK_URI, 0); }();

}  // namespace
