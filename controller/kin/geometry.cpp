// Geometry: workspace, limits, validation, hash.
#include "tau/kin/geometry.hpp"

#include <cmath>
#include <cstring>
#include <numbers>
#include <sstream>

#include "geometry_check.hpp"
#include "tau/kin/hash.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/kin/params.hpp"

namespace tau::kin {
namespace {

constexpr double kParallelToleranceM = 1e-9;

std::string key_of(int index) {
  return "design." + std::string(param_name(index));
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(12);
  s << v;
  return s.str();
}

}  // namespace

bool Workspace::contains(const Vec3& tcp_m) const noexcept {
  const double r = std::hypot(tcp_m.x(), tcp_m.y());
  const double az = std::atan2(tcp_m.y(), tcp_m.x());
  return r >= radius_min_m && r <= radius_max_m && tcp_m.z() >= z_min_m && tcp_m.z() <= z_max_m &&
         az >= azimuth_min_rad && az <= azimuth_max_rad;
}

Vec3 Workspace::to_cartesian(double radius_m, double azimuth_rad, double z_m) noexcept {
  return Vec3(radius_m * std::cos(azimuth_rad), radius_m * std::sin(azimuth_rad), z_m);
}

void Geometry::add_error(std::string_view parameter, double delta) {
  const std::optional<int> index = param_index(parameter);
  if (!index) {
    throw GeometryError("unknown parameter '" + std::string(parameter) +
                        "' (names: arm1.bx .. arm3.off, link1.ux .. link6.L, tcp.x/y/z; "
                        "see `tau-kin params`)");
  }
  if (!std::isfinite(delta)) {
    throw GeometryError("error of '" + std::string(parameter) + "' must be a finite number");
  }
  errors[*index] += delta;
}

bool Geometry::within_limits(const Vec3& theta_rad) const noexcept {
  for (int i = 0; i < 3; ++i) {
    if (!(theta_rad[i] >= limits.theta_min_rad && theta_rad[i] <= limits.theta_max_rad)) {
      return false;
    }
  }
  for (int i = 1; i < 3; ++i) {
    const double rel = wrap_angle(theta_rad[i] - theta_rad[0]);
    if (!(rel >= limits.relative_min_rad && rel <= limits.relative_max_rad)) return false;
  }
  return true;
}

namespace detail {
namespace {

using Problem = std::optional<GeometryProblem>;

Vec3 u_of(const ParamVector& g, int link) {
  return Vec3(g[link_index(link, LinkParam::kUx)], g[link_index(link, LinkParam::kUy)],
              g[link_index(link, LinkParam::kUz)]);
}

Vec3 w_of(const ParamVector& g, int link) {
  return Vec3(g[link_index(link, LinkParam::kWx)], g[link_index(link, LinkParam::kWy)],
              g[link_index(link, LinkParam::kWz)]);
}

double length_of(const ParamVector& g, int link) {
  return g[link_index(link, LinkParam::kL)];
}

// Every design value and every error a finite number.
Problem finite_parameters(const Geometry& geometry) {
  const ParamVector& g = geometry.nominal;
  for (int i = 0; i < kNumParams; ++i) {
    if (!std::isfinite(g[i])) {
      return GeometryProblem{key_of(i),
                             "design " + std::string(param_name(i)) + " is not a finite number"};
    }
    if (!std::isfinite(geometry.errors[i])) {
      return GeometryProblem{"errors." + std::string(param_name(i)),
                             "error of " + std::string(param_name(i)) + " is not a finite number"};
    }
  }
  return std::nullopt;
}

// Arm axes on the column: the closed forms (and the rotational symmetry) assume it.
Problem arm_axes_on_column(const Geometry& geometry) {
  const ParamVector& g = geometry.nominal;
  for (int arm = 1; arm <= kNumArms; ++arm) {
    for (ArmParam p :
         {ArmParam::kBx, ArmParam::kBy, ArmParam::kBrx, ArmParam::kBry, ArmParam::kOff}) {
      const int i = arm_index(arm, p);
      if (g[i] != 0.0) {
        return GeometryProblem{
            key_of(i), "design " + std::string(param_name(i)) + " = " + fmt(g[i]) +
                           " must be 0: the design's arm axes lie on the column "
                           "(bx = by = brx = bry = off = 0); put the deviation in [errors]"};
      }
    }
  }
  return std::nullopt;
}

// Links of zero (or negative) length, in the design and in the real robot.
Problem positive_link_lengths(const Geometry& geometry) {
  const ParamVector& g = geometry.nominal;
  for (int link = 1; link <= kNumLinks; ++link) {
    const int i = link_index(link, LinkParam::kL);
    if (!(g[i] > 0.0)) {
      return GeometryProblem{key_of(i), "design " + std::string(param_name(i)) + " = " + fmt(g[i]) +
                                            ": a link length must be > 0"};
    }
    if (!(g[i] + geometry.errors[i] > 0.0)) {
      return GeometryProblem{"errors." + std::string(param_name(i)),
                             "design + error of " + std::string(param_name(i)) + " = " +
                                 fmt(g[i] + geometry.errors[i]) + ": a link length must be > 0"};
    }
  }
  return std::nullopt;
}

// Arm 1: links 1..3 parallel (u_j − w_j equal) and equally long.
Problem arm1_links_parallel(const Geometry& geometry) {
  const ParamVector& g = geometry.nominal;
  const Vec3 d1 = u_of(g, 1) - w_of(g, 1);
  for (int link : {2, 3}) {
    const Vec3 dj = u_of(g, link) - w_of(g, link);
    for (int c = 0; c < 3; ++c) {
      if (std::abs(dj[c] - d1[c]) > kParallelToleranceM) {
        static constexpr const char* kAxis = "xyz";
        const int i = link_index(link, static_cast<LinkParam>(c));
        return GeometryProblem{
            key_of(i), std::string("design link") + std::to_string(link) + ": u" + kAxis[c] +
                           " - w" + kAxis[c] + " = " + fmt(dj[c]) + " differs from link1's " +
                           fmt(d1[c]) +
                           "; the links of arm 1 must be parallel (u_j - w_j equal for links "
                           "1-3, kinematics.md §4); put the deviation in [errors]"};
      }
    }
    if (std::abs(length_of(g, link) - length_of(g, 1)) > kParallelToleranceM) {
      return GeometryProblem{key_of(link_index(link, LinkParam::kL)),
                             "design link" + std::to_string(link) +
                                 ".L = " + fmt(length_of(g, link)) +
                                 " differs from link1.L = " + fmt(length_of(g, 1)) +
                                 "; the links of arm 1 must be equally long"};
    }
  }
  return std::nullopt;
}

// Arm 2: u4 − u5 = w4 − w5, vertical, equal lengths.
Problem arm2_links_parallel(const Geometry& geometry) {
  const ParamVector& g = geometry.nominal;
  const Vec3 du = u_of(g, 4) - u_of(g, 5);
  const Vec3 dw = w_of(g, 4) - w_of(g, 5);
  constexpr const char* kWhy =
      "; arm 2 needs u4 - u5 = w4 - w5 vertical (kinematics.md §4); put the deviation in "
      "[errors]";
  if (std::abs(du.x()) > kParallelToleranceM || std::abs(du.y()) > kParallelToleranceM) {
    const int i =
        link_index(5, std::abs(du.x()) > kParallelToleranceM ? LinkParam::kUx : LinkParam::kUy);
    return GeometryProblem{key_of(i), "design link5.u differs from link4.u horizontally by (" +
                                          fmt(-du.x()) + ", " + fmt(-du.y()) + ") m" + kWhy};
  }
  if (std::abs(dw.x()) > kParallelToleranceM || std::abs(dw.y()) > kParallelToleranceM) {
    const int i =
        link_index(5, std::abs(dw.x()) > kParallelToleranceM ? LinkParam::kWx : LinkParam::kWy);
    return GeometryProblem{key_of(i), "design link5.w differs from link4.w horizontally by (" +
                                          fmt(-dw.x()) + ", " + fmt(-dw.y()) + ") m" + kWhy};
  }
  if (std::abs(du.z() - dw.z()) > kParallelToleranceM) {
    return GeometryProblem{
        key_of(link_index(5, LinkParam::kWz)),
        "design u4z - u5z = " + fmt(du.z()) + " but w4z - w5z = " + fmt(dw.z()) + kWhy};
  }
  if (std::abs(length_of(g, 5) - length_of(g, 4)) > kParallelToleranceM) {
    return GeometryProblem{key_of(link_index(5, LinkParam::kL)),
                           "design link5.L = " + fmt(length_of(g, 5)) + " differs from link4.L = " +
                               fmt(length_of(g, 4)) + "; the links of arm 2 must be equally long"};
  }
  return std::nullopt;
}

Problem joint_limits_ordered(const Geometry& geometry) {
  const JointLimits& lim = geometry.limits;
  if (!std::isfinite(lim.theta_min_rad) || !std::isfinite(lim.theta_max_rad) ||
      !(lim.theta_min_rad < lim.theta_max_rad)) {
    return GeometryProblem{"limits.theta_deg", "joint limits must be finite with min < max"};
  }
  if (!std::isfinite(lim.relative_min_rad) || !std::isfinite(lim.relative_max_rad) ||
      !(lim.relative_min_rad < lim.relative_max_rad)) {
    return GeometryProblem{"limits.relative_deg",
                           "relative joint limits must be finite with min < max"};
  }
  return std::nullopt;
}

Problem workspace_box_ordered(const Geometry& geometry) {
  const Workspace& ws = geometry.workspace;
  if (!std::isfinite(ws.radius_min_m) || !std::isfinite(ws.radius_max_m) ||
      !(ws.radius_min_m >= 0.0 && ws.radius_min_m < ws.radius_max_m)) {
    return GeometryProblem{"workspace.radius_m",
                           "workspace radius must be finite with 0 <= min < max"};
  }
  if (!std::isfinite(ws.z_min_m) || !std::isfinite(ws.z_max_m) || !(ws.z_min_m < ws.z_max_m)) {
    return GeometryProblem{"workspace.z_m", "workspace z must be finite with min < max"};
  }
  if (!std::isfinite(ws.azimuth_min_rad) || !std::isfinite(ws.azimuth_max_rad) ||
      !(ws.azimuth_min_rad < ws.azimuth_max_rad) || ws.azimuth_min_rad < -std::numbers::pi ||
      ws.azimuth_max_rad > std::numbers::pi) {
    return GeometryProblem{"workspace.azimuth_deg",
                           "workspace azimuth must be finite with -180 <= min < max <= 180"};
  }
  return std::nullopt;
}

// The checks in the order they run: the first one that fails is the problem reported.
constexpr Problem (*kChecks[])(const Geometry&) = {
    finite_parameters,   arm_axes_on_column,   positive_link_lengths, arm1_links_parallel,
    arm2_links_parallel, joint_limits_ordered, workspace_box_ordered,
};

}  // namespace

std::optional<GeometryProblem> find_problem(const Geometry& geometry) {
  for (const auto check : kChecks) {
    if (Problem problem = check(geometry)) return problem;
  }
  return std::nullopt;
}

}  // namespace detail

void validate(const Geometry& geometry) {
  if (std::optional<detail::GeometryProblem> problem = detail::find_problem(geometry)) {
    const std::string who = geometry.name.empty() ? std::string("geometry") : geometry.name;
    throw GeometryError(who + ": " + problem->message);
  }
}

std::uint64_t geometry_hash(const Geometry& geometry) noexcept {
  std::uint64_t h = kFnv1a64Offset;
  auto mix_bytes = [&h](const void* data, std::size_t n) { h = fnv1a64(data, n, h); };
  auto mix = [&](double v) {
    const double normalized = v + 0.0;  // -0.0 -> +0.0
    std::uint64_t bits = 0;
    std::memcpy(&bits, &normalized, sizeof bits);
    mix_bytes(&bits, sizeof bits);
  };
  for (int i = 0; i < kNumParams; ++i) mix(geometry.nominal[i]);
  for (int i = 0; i < kNumParams; ++i) mix(geometry.errors[i]);
  for (Branch b : geometry.branches) {
    const auto v = static_cast<std::int8_t>(b);
    mix_bytes(&v, 1);
  }
  const auto mode = static_cast<std::uint8_t>(geometry.assembly_mode);
  mix_bytes(&mode, 1);
  for (double v : {geometry.limits.theta_min_rad, geometry.limits.theta_max_rad,
                   geometry.limits.relative_min_rad, geometry.limits.relative_max_rad,
                   geometry.workspace.radius_min_m, geometry.workspace.radius_max_m,
                   geometry.workspace.z_min_m, geometry.workspace.z_max_m,
                   geometry.workspace.azimuth_min_rad, geometry.workspace.azimuth_max_rad}) {
    mix(v);
  }
  return h;
}

Geometry load_geometry_or_reference(const std::filesystem::path& file) {
  if (file.empty()) return reference_geometry();
  return load_geometry(file);
}

}  // namespace tau::kin
