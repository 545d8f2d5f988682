// Cost of one control cycle of the loop logic (feedback in, supervision, motion, IK, setpoint
// out) with an in-process bus, without and with the compensation table, and with the flight
// recorder's part of the cycle (the record made and written into the ring) as the loop thread
// does it after each step.
#include <benchmark/benchmark.h>

#include "support/ideal_drives.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/loop/controller.hpp"
#include "tau/service/flight_recorder.hpp"

namespace {

using tau::loop::Vec3;

using IdealBus = tau::test::IdealDrives;  // tests/support/ideal_drives.hpp

// Back and forth between two points so every measured cycle is a moving one.
void run_moving(benchmark::State& state, const tau::kin::Geometry& g, const tau::comp::Table* t,
                tau::service::FlightRecorder* recorder = nullptr) {
  const Vec3 a(1.25, -0.2, -0.1), b(1.45, 0.3, 0.1);
  Vec3 theta0;
  if (t != nullptr) {
    (void)tau::comp::compensated_ik(*t, g, a, theta0);
  } else {
    theta0 = tau::kin::nominal_ik(g, a).theta_rad;
  }
  IdealBus bus(theta0);
  tau::loop::Controller sut(g, t, tau::loop::ControllerConfig{});
  std::int64_t now = 0;
  std::uint64_t seq = 0;
  auto send = [&](tau::loop::CommandKind kind, const Vec3& target) {
    tau::loop::Command c;
    c.client_id = 1;
    c.seq = ++seq;
    c.kind = kind;
    c.target = {target.x(), target.y(), target.z()};
    (void)sut.commands().try_push(c);
  };
  send(tau::loop::CommandKind::kEnable, a);
  for (int i = 0; i < 20; ++i) sut.step(now += 1'000'000, bus);
  bool to_b = true;
  tau::loop::Reply r;
  tau::canopen::DriveStates drives;  // the master's view, as the service records it
  drives.count = 3;
  tau::loop::CycleStats timing;
  for (auto _ : state) {
    if (sut.mode() == tau::loop::Mode::kHolding) {
      state.PauseTiming();
      send(tau::loop::CommandKind::kMoveTo, to_b ? b : a);
      to_b = !to_b;
      sut.step(now += 1'000'000, bus);  // the cycle that checks and plans the move
      while (sut.replies().try_pop(r)) {
      }
      tau::loop::Event e;
      while (sut.events().try_pop(e)) {
      }
      state.ResumeTiming();
    }
    sut.step(now += 1'000'000, bus);
    if (recorder != nullptr) {
      recorder->record(tau::service::make_flight_record(now, timing, sut, drives));
    }
    tau::loop::Snapshot s;
    while (sut.snapshots().try_pop(s)) benchmark::DoNotOptimize(s);
    tau::loop::Event e;
    while (sut.events().try_pop(e)) benchmark::DoNotOptimize(e);
  }
  if (sut.mode() == tau::loop::Mode::kFault) state.SkipWithError("the controller faulted");
}

void BM_ControllerStepMoving(benchmark::State& state) {
  run_moving(state, tau::kin::reference_geometry(), nullptr);
}
BENCHMARK(BM_ControllerStepMoving);

void BM_ControllerStepMovingCompensated(benchmark::State& state) {
  static const tau::kin::Geometry g = [] {
    tau::kin::Geometry x = tau::kin::reference_geometry();
    x.add_error("link1.L", 0.001);
    x.add_error("arm2.off", 0.0005);
    return x;
  }();
  static const tau::comp::Table table = tau::comp::build_table(g);
  run_moving(state, g, &table);
}
BENCHMARK(BM_ControllerStepMovingCompensated);

// The same cycle and the flight recorder's part of it: 10 s at 1 kHz, the ring always full.
void BM_ControllerStepMovingRecorded(benchmark::State& state) {
  static tau::service::FlightRecorder recorder(10'000, 500);
  run_moving(state, tau::kin::reference_geometry(), nullptr, &recorder);
}
BENCHMARK(BM_ControllerStepMovingRecorded);

}  // namespace
