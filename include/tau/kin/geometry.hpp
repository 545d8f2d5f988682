#pragma once
// The robot geometry: nominal design g0, parameter errors dε (the real robot is g0 + dε),
// working branches, assembly mode, joint limits and workspace. Loaded from TOML (the format is
// documented at the top of controller/data/tau-ref-1.toml); the reference geometry tau-ref-1
// is embedded in the library and is the default everywhere. Loading/saving is not real-time and
// throws GeometryError; the struct itself is plain data read by the real-time functions.
#include <array>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>

#include "tau/kin/types.hpp"

namespace tau::kin {

/// Sign of the acos in a joint's closed-form inverse (kinematics.md §4).
enum class Branch : std::int8_t { kMinus = -1, kPlus = +1 };

/// Which of the two mirror trilateration solutions the forward closed form returns.
enum class AssemblyMode : std::uint8_t { kPlateBelow = 0, kPlateAbove = 1 };

/// Joint limits [rad]: each theta_i in [theta_min_rad, theta_max_rad], and the relative angles
/// theta_2 − theta_1 and theta_3 − theta_1 (wrapped to (−pi, pi]) in [relative_min_rad, relative_max_rad].
struct JointLimits {
  double theta_min_rad = 0.0;
  double theta_max_rad = 0.0;
  double relative_min_rad = 0.0;
  double relative_max_rad = 0.0;
};

/// Workspace box of the TCP in cylindrical coordinates about the column (world z axis).
struct Workspace {
  double radius_min_m = 0.0;
  double radius_max_m = 0.0;
  double z_min_m = 0.0;
  double z_max_m = 0.0;
  double azimuth_min_rad = 0.0;  ///< atan2(y, x) of the TCP
  double azimuth_max_rad = 0.0;

  /// True when the TCP [m, world] lies inside the box (bounds inclusive).
  [[nodiscard]] bool contains(const Vec3& tcp_m) const noexcept;
  /// TCP [m, world] from cylindrical coordinates (radius [m], azimuth [rad], z [m]).
  [[nodiscard]] static Vec3 to_cartesian(double radius_m, double azimuth_rad, double z_m) noexcept;
};

/// Loader/validation failure; what() is "source:line: reason" (line omitted when unknown).
class GeometryError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Geometry {
  std::string name;                ///< e.g. "tau-ref-1"
  ParamVector nominal = ParamVector::Zero();  ///< design g0, order of param_names() [m, rad]
  ParamVector errors = ParamVector::Zero();   ///< parameter errors dε [m, rad]; zero = ideal robot
  std::array<Branch, 3> branches{Branch::kPlus, Branch::kMinus, Branch::kPlus};  ///< per joint
  AssemblyMode assembly_mode = AssemblyMode::kPlateBelow;
  JointLimits limits;
  Workspace workspace;

  /// The real robot's parameters g0 + dε.
  [[nodiscard]] ParamVector actual() const noexcept { return nominal + errors; }
  /// Adds delta [m or rad] to the error of the named parameter; throws GeometryError when unknown.
  void add_error(std::string_view parameter, double delta);
  /// True when theta [rad] satisfies the joint limits (absolute and relative).
  [[nodiscard]] bool within_limits(const Vec3& theta_rad) const noexcept;
};

/// Checks a geometry built in code: finite values, link lengths > 0 (design and design+errors),
/// design arm axes on the column (bx = by = brx = bry = off = 0), parallel-link conditions of §4
/// (arm 1: u_j − w_j equal for links 1..3 and equal L; arm 2: u_4 − u_5 = w_4 − w_5 vertical,
/// equal L), sane limits and workspace. Throws GeometryError naming the parameter and the fix.
void validate(const Geometry& geometry);

/// Parses TOML text; source_name is used in messages ("source:line: reason"). Throws GeometryError.
[[nodiscard]] Geometry parse_geometry(std::string_view toml_text, const std::string& source_name);
/// Loads and validates a geometry file. Throws GeometryError ("file:line: reason").
[[nodiscard]] Geometry load_geometry(const std::filesystem::path& file);
/// TOML text of a geometry in the loader's format (17 significant digits; round-trips exactly).
/// Non-zero errors are written in [errors]; comment is put at the top (may be empty).
[[nodiscard]] std::string to_toml(const Geometry& geometry, std::string_view comment = {});
/// Writes to_toml() to file (e.g. the calibrated geometry from `tau-calib identify`). Throws
/// GeometryError when the file cannot be written.
void save_geometry(const Geometry& geometry, const std::filesystem::path& file,
                   std::string_view comment = {});

/// The reference geometry tau-ref-1 (kinematics.md §8), parsed once from the embedded file.
[[nodiscard]] const Geometry& reference_geometry();
/// The embedded text of controller/data/tau-ref-1.toml.
[[nodiscard]] std::string_view reference_geometry_toml() noexcept;

/// Stable 64-bit FNV-1a hash of everything that defines the robot (nominal, errors, branches,
/// assembly mode, limits, workspace; not the name). For tables built for one geometry.
[[nodiscard]] std::uint64_t geometry_hash(const Geometry& geometry) noexcept;

/// Loads `file`, or returns reference_geometry() when file is empty. Throws GeometryError.
[[nodiscard]] Geometry load_geometry_or_reference(const std::filesystem::path& file);

}  // namespace tau::kin
