#pragma once
// The robot's kinematics as the loop uses them: TCP → joints through the compensation table (or
// the nominal IK of the design when there is none), joints → TCP by the matching forward model.
#include "tau/comp/compensation.hpp"
#include "tau/kin/geometry.hpp"

namespace tau::loop {

using kin::Vec3;

class Arm {
 public:
  /// `table` may be null (nominal IK). Both must outlive the arm.
  Arm(const kin::Geometry& geometry, const comp::Table* table) noexcept
      : geometry_(geometry), table_(table) {}

  /// The joints for a TCP position; false when it has no solution within the joint limits.
  bool joints_for(const Vec3& tcp, Vec3& theta) const noexcept;
  /// The TCP at joint angles (NaN when the forward model has no solution).
  [[nodiscard]] Vec3 tcp_of(const Vec3& theta) const noexcept;
  /// Inside the workspace and with a joint solution.
  [[nodiscard]] bool reachable(const Vec3& tcp) const noexcept {
    Vec3 theta;
    return geometry_.workspace.contains(tcp) && joints_for(tcp, theta);
  }
  [[nodiscard]] const kin::Geometry& geometry() const noexcept { return geometry_; }
  [[nodiscard]] const comp::Table* table() const noexcept { return table_; }

 private:
  const kin::Geometry& geometry_;
  const comp::Table* table_;
};

}  // namespace tau::loop
