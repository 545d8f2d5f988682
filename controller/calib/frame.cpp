#include "tau/calib/frame.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "tau/calib/measurements.hpp"
#include "tau/kin/params.hpp"

namespace tau::calib {

namespace {

kin::Mat3 rx(double a) {
  return Eigen::AngleAxisd(a, kin::Vec3::UnitX()).toRotationMatrix();
}
kin::Mat3 ry(double a) {
  return Eigen::AngleAxisd(a, kin::Vec3::UnitY()).toRotationMatrix();
}
kin::Mat3 rz(double a) {
  return Eigen::AngleAxisd(a, kin::Vec3::UnitZ()).toRotationMatrix();
}

constexpr const char* kPoseHeader = "x,y,z,rx,ry,rz";

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  const auto e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

}  // namespace

RigidTransform RigidTransform::inverse() const {
  RigidTransform t;
  t.R = R.transpose();
  t.p = -(t.R * p);
  return t;
}

RigidTransform RigidTransform::operator*(const RigidTransform& o) const {
  RigidTransform t;
  t.R = R * o.R;
  t.p = R * o.p + p;
  return t;
}

RigidTransform from_pose6(const FramePose6& pose) {
  RigidTransform t;
  t.R = rz(pose(5)) * ry(pose(4)) * rx(pose(3));
  t.p = pose.head<3>();
  return t;
}

FramePose6 to_pose6(const RigidTransform& t) {
  // R = Rz(c)·Ry(b)·Rx(a): R20 = −sin b, R21 = cos b sin a, R22 = cos b cos a,
  // R10 = sin c cos b, R00 = cos c cos b.
  FramePose6 out;
  out.head<3>() = t.p;
  out(4) = std::asin(std::clamp(-t.R(2, 0), -1.0, 1.0));
  out(3) = std::atan2(t.R(2, 1), t.R(2, 2));
  out(5) = std::atan2(t.R(1, 0), t.R(0, 0));
  return out;
}

FramePose6 parse_pose6(const std::string& text, const std::string& what) {
  FramePose6 out;
  const std::vector<std::string_view> fields = csv_fields(text);
  if (fields.size() > 6) {
    throw std::invalid_argument(what + ": expected 6 values x,y,z,rx,ry,rz, got more");
  }
  int n = 0;
  for (const std::string_view field : fields) {
    const CsvNumber v = parse_csv_number(field);
    if (!v.problem.empty()) {
      throw std::invalid_argument(what + ", value " + std::to_string(n + 1) + v.problem);
    }
    out(n++) = v.value;
  }
  if (n != 6) {
    throw std::invalid_argument(what + ": expected 6 values x,y,z,rx,ry,rz (m, rad), got " +
                                std::to_string(n));
  }
  return out;
}

FramePose6 read_pose6_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CsvError(path, 0, "cannot open the tracker file");
  std::string line;
  int line_no = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty() || t.front() == '#') continue;
    if (!header) {
      check_csv_header(path, line_no, t, kPoseHeader);
      header = true;
      continue;
    }
    try {
      return parse_pose6(t, "tracker pose");
    } catch (const std::invalid_argument& e) {
      throw CsvError(path, line_no, e.what());
    }
  }
  throw CsvError(path, line_no,
                 header ? "no tracker pose row after the header"
                        : std::string("empty file: expected the header '") + kPoseHeader + "'");
}

void write_pose6_csv(const std::string& path, const FramePose6& pose) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  out << kPoseHeader << '\n';
  out.precision(17);
  for (int i = 0; i < 6; ++i) out << (i ? "," : "") << pose(i);
  out << '\n';
  out.close();
  if (!out) throw std::runtime_error(path + ": write failed");
}

RigidTransform fit_rigid_transform(const std::vector<kin::Vec3>& from,
                                   const std::vector<kin::Vec3>& to) {
  if (from.size() != to.size() || from.size() < 3) {
    throw std::invalid_argument("rigid registration needs at least 3 point pairs");
  }
  const double n = static_cast<double>(from.size());
  kin::Vec3 ca = kin::Vec3::Zero();
  kin::Vec3 cb = kin::Vec3::Zero();
  for (std::size_t i = 0; i < from.size(); ++i) {
    ca += from[i];
    cb += to[i];
  }
  ca /= n;
  cb /= n;
  kin::Mat3 H = kin::Mat3::Zero();
  for (std::size_t i = 0; i < from.size(); ++i) H += (from[i] - ca) * (to[i] - cb).transpose();
  const Eigen::JacobiSVD<kin::Mat3> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (svd.singularValues()(1) <= 1e-12 * std::max(svd.singularValues()(0), 1e-300)) {
    throw std::invalid_argument("rigid registration: the points lie on one line");
  }
  kin::Mat3 D = kin::Mat3::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) D(2, 2) = -1.0;
  RigidTransform t;
  t.R = svd.matrixV() * D * svd.matrixU().transpose();
  t.p = cb - t.R * ca;
  return t;
}

kin::Geometry transform_geometry(const kin::Geometry& geometry, const RigidTransform& T) {
  kin::Geometry out = geometry;
  const kin::ParamVector g = geometry.actual();
  kin::ParamVector moved = g;
  for (int arm = 1; arm <= 3; ++arm) {
    const int b0 = kin::arm_index(arm, kin::ArmParam::kBx);
    const kin::Vec3 b(g(b0), g(b0 + 1), g(b0 + 2));
    const kin::Vec3 b_new = T.apply(b);
    // T_arm = Trans(b)·Rx(brx)·Ry(bry)·Rz(θ + off); T·T_arm = Trans(R b + p)·R·Rx·Ry·Rz(off)·Rz(θ).
    const kin::Mat3 r_n = T.R * rx(g(kin::arm_index(arm, kin::ArmParam::kBrx))) *
                          ry(g(kin::arm_index(arm, kin::ArmParam::kBry))) *
                          rz(g(kin::arm_index(arm, kin::ArmParam::kOff)));
    // r_n = Rx(a)·Ry(b)·Rz(c): R02 = sin b, R12 = −sin a cos b, R22 = cos a cos b,
    // R01 = −cos b sin c, R00 = cos b cos c.
    const double a = std::atan2(-r_n(1, 2), r_n(2, 2));
    const double bb = std::asin(std::clamp(r_n(0, 2), -1.0, 1.0));
    const double c = std::atan2(-r_n(0, 1), r_n(0, 0));
    for (int i = 0; i < 3; ++i) moved(b0 + i) = b_new(i);
    moved(kin::arm_index(arm, kin::ArmParam::kBrx)) = a;
    moved(kin::arm_index(arm, kin::ArmParam::kBry)) = bb;
    moved(kin::arm_index(arm, kin::ArmParam::kOff)) = c;
  }
  out.errors = moved - geometry.nominal;
  return out;
}

}  // namespace tau::calib
