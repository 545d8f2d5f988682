// Benchmarks of the compensation path: table lookup, the compensated inverse (nominal IK +
// lookup) against an exact full-model inverse per call, and the table build.
#include <benchmark/benchmark.h>

#include <vector>

#include "tau/calib/calibration.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

namespace kin = tau::kin;
namespace comp = tau::comp;

const kin::Geometry& real_robot() {
  static const kin::Geometry g = [] {
    kin::Geometry r = kin::reference_geometry();
    tau::calib::randomize_errors(r, 0.5e-3, 0.5e-3, 2);
    return r;
  }();
  return g;
}

const comp::Table& full_table() {
  static const comp::Table t = comp::build_table(real_robot());
  return t;
}

const std::vector<kin::Vec3>& targets() {
  static const std::vector<kin::Vec3> p = tau::calib::random_workspace_points(real_robot(), 4096, 5);
  return p;
}

// Along a trajectory (what the loop does: successive targets 1 mm apart), the stencil stays
// in cache; the random targets() measure cold lookups all over the 7 MB table.
const std::vector<kin::Vec3>& path() {
  static const std::vector<kin::Vec3> p = [] {
    std::vector<kin::Vec3> out;
    for (int i = 0; i < 4096; ++i) {
      const double s = i / 4096.0;
      out.push_back(kin::Workspace::to_cartesian(1.25 + 0.2 * s, -1.0 + 2.0 * s, -0.15 + 0.3 * s));
    }
    return out;
  }();
  return p;
}

// Throughput: independent lookups, which the CPU may overlap.
void lookup_throughput(benchmark::State& state, const std::vector<kin::Vec3>& p) {
  const comp::Table& t = full_table();
  std::size_t i = 0;
  Eigen::Vector3d d;
  for (auto _ : state) {
    benchmark::DoNotOptimize(t.lookup(p[i++ & 4095], d));
    benchmark::DoNotOptimize(d);
  }
  state.counters["table_MB"] = static_cast<double>(t.payload_bytes()) / 1e6;
}

// Latency: the next point depends on the last result (through a term that is always zero but
// the CPU cannot know), so lookups do not overlap, as in the loop where one runs per cycle.
void lookup_latency(benchmark::State& state, const std::vector<kin::Vec3>& p) {
  const comp::Table& t = full_table();
  std::size_t i = 0;
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  for (auto _ : state) {
    const auto chain = static_cast<std::size_t>(d.x() * 0.0);
    benchmark::DoNotOptimize(t.lookup(p[(i++ + chain) & 4095], d));
  }
}

void BM_TableLookup(benchmark::State& state) { lookup_throughput(state, targets()); }
BENCHMARK(BM_TableLookup);
void BM_TableLookupLatency(benchmark::State& state) { lookup_latency(state, targets()); }
BENCHMARK(BM_TableLookupLatency);
void BM_TableLookupPath(benchmark::State& state) { lookup_throughput(state, path()); }
BENCHMARK(BM_TableLookupPath);
void BM_TableLookupPathLatency(benchmark::State& state) { lookup_latency(state, path()); }
BENCHMARK(BM_TableLookupPathLatency);

// Runs f(x) once per iteration, x cycling through the 4096 points.
template <typename F>
void over_points(benchmark::State& state, const std::vector<kin::Vec3>& p, F&& f) {
  std::size_t i = 0;
  for (auto _ : state) f(p[i++ & 4095]);
}

void compensated_ik_over(benchmark::State& state, const std::vector<kin::Vec3>& p) {
  const comp::Table& t = full_table();
  const kin::Geometry& g = real_robot();
  kin::Vec3 theta;
  over_points(state, p, [&](const kin::Vec3& x) {
    benchmark::DoNotOptimize(comp::compensated_ik(t, g, x, theta));
    benchmark::DoNotOptimize(theta);
  });
}

void BM_CompensatedIkPath(benchmark::State& state) { compensated_ik_over(state, path()); }
BENCHMARK(BM_CompensatedIkPath);

void BM_CompensatedIk(benchmark::State& state) { compensated_ik_over(state, targets()); }
BENCHMARK(BM_CompensatedIk);

void BM_NominalIk(benchmark::State& state) {
  const kin::Geometry& g = real_robot();
  over_points(state, targets(),
              [&](const kin::Vec3& x) { benchmark::DoNotOptimize(kin::nominal_ik(g, x)); });
}
BENCHMARK(BM_NominalIk);

// The exact alternative the table replaces: Newton on theta over the full-model FK, started
// like the table's builder (kin::IkStart::kTcpOffsetPose; formerly comp::exact_ik).
void BM_ExactFullModelIk(benchmark::State& state) {
  const kin::Geometry& g = real_robot();
  const kin::InverseOptions start{.start = kin::IkStart::kTcpOffsetPose};
  over_points(state, targets(), [&](const kin::Vec3& x) {
    benchmark::DoNotOptimize(kin::full_ik(g, x, start));
  });
}
BENCHMARK(BM_ExactFullModelIk);

void BM_KinFullIk(benchmark::State& state) {
  const kin::Geometry& g = real_robot();
  over_points(state, targets(),
              [&](const kin::Vec3& x) { benchmark::DoNotOptimize(kin::full_ik(g, x)); });
}
BENCHMARK(BM_KinFullIk);

void BM_FirstOrderCorrection(benchmark::State& state) {
  const kin::Geometry& g = real_robot();
  kin::Vec3 d;
  over_points(state, targets(), [&](const kin::Vec3& x) {
    benchmark::DoNotOptimize(comp::first_order_correction(g, x, d));
    benchmark::DoNotOptimize(d);
  });
}
BENCHMARK(BM_FirstOrderCorrection);

// The whole default table on both cores (the limit: 60 s on this machine).
void BM_TableBuild(benchmark::State& state) {
  std::size_t nodes = 0;
  std::size_t bytes = 0;
  for (auto _ : state) {
    const comp::Table t = comp::build_table(real_robot(), comp::kDefaultSpacingM, 2);
    nodes = t.node_count();
    bytes = t.payload_bytes();
  }
  state.counters["nodes"] = static_cast<double>(nodes);
  state.counters["table_MB"] = static_cast<double>(bytes) / 1e6;
}
BENCHMARK(BM_TableBuild)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace
