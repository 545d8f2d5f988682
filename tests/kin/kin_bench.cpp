// Benchmarks of the control-path kinematics at tau-ref-1 (targets on the 2-core build machine:
// IK ≤ 150 ns, FK ≤ 150 ns, full FK ≤ 5 µs, J ≤ 2 µs).
#include <benchmark/benchmark.h>

#include <vector>

#include "tau/kin/kinematics.hpp"

namespace {

using namespace tau::kin;

// A fixed set of workspace targets so branches and caches behave like a real trajectory.
std::vector<Vec3> targets() {
  std::vector<Vec3> out;
  for (int i = 0; i < 64; ++i) {
    out.push_back(Workspace::to_cartesian(1.2 + 0.3 * (i % 8) / 7.0, -2.5 + 5.0 * i / 63.0,
                                          -0.2 + 0.4 * ((i * 5) % 8) / 7.0));
  }
  return out;
}

Geometry real_robot() {
  Geometry geo = reference_geometry();
  for (int i = 0; i < kNumParams; ++i) geo.errors[i] = 0.5e-3 * (((i * 37) % 11) - 5) / 5.0;
  return geo;
}

std::vector<Vec3> joint_targets(const Geometry& geo) {
  std::vector<Vec3> out;
  for (const Vec3& x : targets()) out.push_back(nominal_ik(geo, x).theta_rad);
  return out;
}

void BM_NominalIk(benchmark::State& state) {
  const Geometry& geo = reference_geometry();
  const std::vector<Vec3> xs = targets();
  std::size_t i = 0;
  for (auto _ : state) {
    IkResult r = nominal_ik(geo, xs[i++ & 63]);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_NominalIk);

void BM_NominalFk(benchmark::State& state) {
  const Geometry& geo = reference_geometry();
  const std::vector<Vec3> thetas = joint_targets(geo);
  std::size_t i = 0;
  for (auto _ : state) {
    FkResult r = nominal_fk(geo, thetas[i++ & 63]);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_NominalFk);

// Full model, all 63 parameters in error (σ ≈ 0.5 mm / 0.5 mrad), from the closed form.
void BM_FullFk(benchmark::State& state) {
  const Geometry geo = real_robot();
  const std::vector<Vec3> thetas = joint_targets(geo);
  std::size_t i = 0;
  int iterations = 0;
  for (auto _ : state) {
    FullFkResult r = full_fk(geo, thetas[i++ & 63]);
    iterations += r.iterations;
    benchmark::DoNotOptimize(r);
  }
  state.counters["newton_iterations"] =
      benchmark::Counter(static_cast<double>(iterations), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_FullFk);

// Pose and TCP sensitivity J = −J1⁻¹·J2 (6×63) and J_tcp,g (3×63) at a solved pose.
void BM_Jacobian(benchmark::State& state) {
  const Geometry geo = real_robot();
  const ParamVector g = geo.actual();
  std::vector<std::pair<Vec3, Pose>> points;
  for (const Vec3& theta : joint_targets(geo)) points.emplace_back(theta, full_fk(geo, theta).pose);
  std::size_t i = 0;
  Mat6xP pose_j;
  Mat3xP tcp_j;
  for (auto _ : state) {
    const auto& [theta, pose] = points[i++ & 63];
    Status s = sensitivity(g, theta, pose, pose_j, tcp_j);
    benchmark::DoNotOptimize(s);
    benchmark::DoNotOptimize(pose_j.data());
    benchmark::DoNotOptimize(tcp_j.data());
  }
}
BENCHMARK(BM_Jacobian);

// Not a target, for the compensation engineer: the exact inverse of the real robot.
void BM_FullIk(benchmark::State& state) {
  const Geometry geo = real_robot();
  const std::vector<Vec3> xs = targets();
  std::size_t i = 0;
  for (auto _ : state) {
    FullIkResult r = full_ik(geo, xs[i++ & 63]);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_FullIk);

}  // namespace
