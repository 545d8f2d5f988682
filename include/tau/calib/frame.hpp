#pragma once
// Frames of a calibration cell: the laser tracker's pose in the robot's base frame, the rigid
// registration that starts its estimate, and a geometry moved as a whole (the same robot seen
// from another base frame). Not real-time: these functions allocate and throw.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "tau/kin/geometry.hpp"
#include "tau/kin/types.hpp"

namespace tau::calib {

/// A rigid transform y = R·x + p. As a tracker pose it is T_base_tracker: the tracker's
/// position p [m] and orientation R in the robot's base frame, so that a point measured in the
/// tracker's frame x_t is R·x_t + p in the base frame.
struct RigidTransform {
  kin::Mat3 R = kin::Mat3::Identity();
  kin::Vec3 p = kin::Vec3::Zero();  ///< [m]

  [[nodiscard]] kin::Vec3 apply(const kin::Vec3& x) const { return R * x + p; }
  [[nodiscard]] RigidTransform inverse() const;
  [[nodiscard]] RigidTransform operator*(const RigidTransform& o) const;
};

/// (x, y, z [m], rx, ry, rz [rad]) with R = Rz(rz)·Ry(ry)·Rx(rx) (turn about the base's x, then
/// y, then z axis), the order of `--tracker-pose`.
using FramePose6 = Eigen::Matrix<double, 6, 1>;
[[nodiscard]] RigidTransform from_pose6(const FramePose6& pose);
/// Inverse of from_pose6 (ry in [−pi/2, pi/2]).
[[nodiscard]] FramePose6 to_pose6(const RigidTransform& t);

/// Parses "x,y,z,rx,ry,rz"; what names the option or file in errors. Throws std::invalid_argument.
[[nodiscard]] FramePose6 parse_pose6(const std::string& text, const std::string& what);
/// A tracker file: the header `x,y,z,rx,ry,rz` and one row (as written by `identify --frame
/// tracker --tracker-out`). Throws CsvError (`FILE:LINE: problem`).
[[nodiscard]] FramePose6 read_pose6_csv(const std::string& path);
void write_pose6_csv(const std::string& path, const FramePose6& pose);

/// Least-squares rigid registration (Kabsch/Horn): the T minimising Σ|T·from_k − to_k|².
/// Throws std::invalid_argument for fewer than 3 pairs or points on one line.
[[nodiscard]] RigidTransform fit_rigid_transform(const std::vector<kin::Vec3>& from,
                                                 const std::vector<kin::Vec3>& to);

/// The same physical robot described in a base frame moved by T: every arm frame T_arm becomes
/// T·T_arm (arm positions, tilts and drive offsets change; joints, links, TCP do not), so its
/// TCP at any joint angles is T·TCP. Only `errors` change. Exact, not first order.
[[nodiscard]] kin::Geometry transform_geometry(const kin::Geometry& geometry, const RigidTransform& T);

}  // namespace tau::calib
