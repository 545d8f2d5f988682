#pragma once
// Internal: geometry validation shared by validate() and the TOML loader (which adds file:line).
#include <optional>
#include <numbers>
#include <string>

#include "tau/kin/geometry.hpp"

namespace tau::kin::detail {

struct GeometryProblem {
  std::string key;      ///< file key the problem belongs to, e.g. "design.link2.L", "limits.theta_deg"
  std::string message;  ///< the reason and the fix
};

/// The first problem of a geometry, or nullopt when it is valid.
[[nodiscard]] std::optional<GeometryProblem> find_problem(const Geometry& geometry);

/// Conversion used by the loader and the writer (kept identical so values round-trip).
inline constexpr double kDegToRad = std::numbers::pi / 180.0;

}  // namespace tau::kin::detail
