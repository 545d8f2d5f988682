#include "tau/calib/verify.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tau/calib/calibration.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"

namespace tau::calib {

ErrorStats error_stats(const std::vector<double>& errors_m) {
  ErrorStats s;
  double sum = 0.0;
  for (double x : errors_m) {
    s.max_m = std::max(s.max_m, x);
    sum += x * x;
  }
  s.rms_m = errors_m.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(errors_m.size()));
  return s;
}

CompensationCheck verify_compensation(const kin::Geometry& geometry, const comp::Table& table,
                                      int count, std::uint64_t seed) {
  CompensationCheck out;
  out.points = random_workspace_points(geometry, count, seed);
  out.none_m.reserve(out.points.size());
  out.first_order_m.reserve(out.points.size());
  out.table_m.reserve(out.points.size());
  for (const kin::Vec3& x : out.points) {
    const kin::IkResult nominal = kin::nominal_ik(geometry, x);
    if (nominal.status != kin::Status::kOk) {
      throw std::runtime_error("nominal IK failed inside the workspace: " +
                               std::string(kin::to_string(nominal.status)));
    }
    kin::Vec3 d;
    if (!comp::first_order_correction(geometry, x, d)) {
      throw std::runtime_error("first-order correction failed");
    }
    kin::Vec3 theta;
    const comp::CompStatus cs = comp::compensated_ik(table, geometry, x, theta);
    if (cs != comp::CompStatus::kOk) {
      throw std::runtime_error(std::string("compensated IK failed inside the workspace: ") +
                               comp::to_string(cs));
    }
    const kin::Vec3 t1 = nominal.theta_rad + d;
    const kin::FullFkResult f0 = kin::full_fk(geometry, nominal.theta_rad);
    const kin::FullFkResult f1 = kin::full_fk(geometry, t1);
    const kin::FullFkResult f2 = kin::full_fk(geometry, theta);
    if (f0.status != kin::Status::kOk || f1.status != kin::Status::kOk ||
        f2.status != kin::Status::kOk) {
      throw std::runtime_error("forward kinematics of the real robot failed inside the workspace");
    }
    out.none_m.push_back((f0.tcp_m - x).norm());
    out.first_order_m.push_back((f1.tcp_m - x).norm());
    out.table_m.push_back((f2.tcp_m - x).norm());
  }
  out.none = error_stats(out.none_m);
  out.first_order = error_stats(out.first_order_m);
  out.table = error_stats(out.table_m);
  return out;
}

HeldOutCheck verify_heldout(const kin::Geometry& model, const std::vector<Measurement>& measurements,
                            const RigidTransform& tracker, const comp::Table* table) {
  HeldOutCheck out;
  const RigidTransform to_tracker = tracker.inverse();
  const kin::ParamVector g = model.actual();
  for (std::size_t k = 0; k < measurements.size(); ++k) {
    const Measurement& m = measurements[k];
    const kin::FullFkResult fk = kin::full_fk(model, m.theta_rad);
    if (fk.status != kin::Status::kOk) {
      throw MeasurementError(m, k, std::string("the calibrated model cannot reach these joint angles (") +
                                       kin::to_string(fk.status) + ")");
    }
    out.residual_m.push_back((to_tracker.apply(fk.tcp_m) - m.tcp_m).norm());
    if (table) {
      const kin::Vec3 x = tracker.apply(m.tcp_m);
      kin::Vec3 theta;
      const comp::CompStatus cs = comp::compensated_ik(*table, model, x, theta);
      if (cs != comp::CompStatus::kOk) {
        throw MeasurementError(m, k, std::string("the table cannot command the measured TCP (") +
                                         comp::to_string(cs) + ")");
      }
      kin::Mat3 jt;
      if (kin::joint_jacobian(g, m.theta_rad, fk.pose, jt) != kin::Status::kOk) {
        throw MeasurementError(m, k, "singular configuration");
      }
      out.table_m.push_back((jt * (theta - m.theta_rad)).norm());
    }
  }
  out.residual = error_stats(out.residual_m);
  out.table = error_stats(out.table_m);
  return out;
}

std::vector<int> histogram(const std::vector<double>& values, int bins, double max_value) {
  if (bins <= 0 || !(max_value > 0.0)) throw std::invalid_argument("histogram: bins and range must be positive");
  std::vector<int> out(static_cast<std::size_t>(bins), 0);
  for (double v : values) {
    const auto i = static_cast<long>(std::floor(v / max_value * bins));
    ++out[static_cast<std::size_t>(std::clamp(i, 0L, static_cast<long>(bins) - 1))];
  }
  return out;
}

}  // namespace tau::calib
