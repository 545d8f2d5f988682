#include "tau/loop/arm.hpp"

#include <cmath>

#include "tau/kin/full_model.hpp"
#include "tau/kin/nominal.hpp"

namespace tau::loop {

bool Arm::joints_for(const Vec3& tcp, Vec3& theta) const noexcept {
  if (table_ != nullptr) {
    return comp::compensated_ik(*table_, geometry_, tcp, theta) == comp::CompStatus::kOk;
  }
  const kin::IkResult ik = kin::nominal_ik(geometry_, tcp);
  if (ik.status != kin::Status::kOk) return false;
  theta = ik.theta_rad;
  return true;
}

Vec3 Arm::tcp_of(const Vec3& theta) const noexcept {
  if (table_ != nullptr) {
    const kin::FullFkResult fk = kin::full_fk(geometry_, theta);
    if (fk.status == kin::Status::kOk) return fk.tcp_m;
  } else {
    const kin::FkResult fk = kin::nominal_fk(geometry_, theta);
    if (fk.status == kin::Status::kOk) return fk.tcp_m;
  }
  return Vec3::Constant(std::nan(""));
}

}  // namespace tau::loop
