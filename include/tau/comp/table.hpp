#pragma once
// Precomputed joint-correction table over the workspace (design note §6).
//
// The table samples a 3-vector field f(x) (the exact joint correction dθ = θ_real(x) − θ_nominal(x)
// of a calibrated robot, in rad) on a regular grid in cylindrical coordinates about the column
// axis: radius r [m], azimuth φ [rad] (atan2(y, x)), height z [m]. The loop evaluates it by
// tricubic Catmull–Rom interpolation (trilinear leaves up to 1.5 µm at 20 mm, tricubic 0.013 µm).
//
// One ghost node lies outside the workspace on every side, so the 4×4×4 stencil exists in every
// cell of the workspace box. The nodes are stored as float32 (a correction of up to 10 mrad
// rounds to < 1 nrad, < 2 nm at the TCP, far below the 0.05 µm goal; half the memory traffic of
// float64), z fastest, then r, then φ. The lookup sums the stencil's 16 (φ, r) rows in float
// SIMD vectors (a few more float ulps, < 3 nm at the TCP) and the weights and the last step
// along z in double; the azimuth comes from tau::kin::fast_atan2, not libm's atan2.
#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

namespace tau::comp {

/// Workspace box of the table (cylindrical, about the world z axis) and the node spacing.
struct GridSpec {
  double r_min_m = 1.20;
  double r_max_m = 1.50;
  double phi_min_rad = -150.0 * std::numbers::pi / 180.0;
  double phi_max_rad = 150.0 * std::numbers::pi / 180.0;
  double z_min_m = -0.20;
  double z_max_m = 0.20;
  /// Node spacing [m]; along the azimuth it is the arc length at r_max_m.
  double spacing_m = 0.020;
  /// Per-axis spacing [m] overriding spacing_m when > 0 (azimuth: arc length at r_max_m).
  double spacing_r_m = 0.0;
  double spacing_phi_m = 0.0;
  double spacing_z_m = 0.0;
};

/// One grid axis: node i sits at origin + i·step, i = 0..count-1 (nodes 0 and count-1 are ghosts).
struct GridAxis {
  double origin = 0.0;
  double step = 1.0;
  std::uint32_t count = 0;
};

/// Result of a lookup on the real-time path.
enum class LookupResult : std::uint8_t {
  kOk = 0,
  kOutside = 1,  ///< the point lies outside the table's workspace box; the output is zero
};

/// Computes the field at one node (tcp_m in world frame) — may throw; called from several threads.
using NodeFunction = std::function<Eigen::Vector3d(const Eigen::Vector3d& tcp_m)>;

class Table {
 public:
  static constexpr std::uint32_t kFormatVersion = 1;

  Table() = default;

  /// Builds the table: evaluates `node` at every node on `threads` threads (0 = all cores).
  /// Throws std::invalid_argument for a bad spec and rethrows the first node failure.
  static Table build(const GridSpec& spec, std::uint64_t geometry_hash, const NodeFunction& node,
                     unsigned threads = 0);

  /// Writes the versioned binary file (header, payload, FNV-1a 64 checksum). Throws on I/O error.
  void save(const std::string& path) const;

  /// Reads and validates a table file. Throws std::runtime_error naming the file and the fix for
  /// a missing, truncated, corrupt, foreign or wrong-version file.
  static Table load(const std::string& path);
  /// As load(), and also refuses a table built for a geometry with another hash.
  static Table load(const std::string& path, std::uint64_t expected_geometry_hash);

  /// Interpolated field at a world TCP position. Real-time safe: noexcept, no allocation,
  /// constant time. Outside the workspace box returns kOutside and sets value to zero.
  LookupResult lookup(const Eigen::Vector3d& tcp_m, Eigen::Vector3d& value) const noexcept;

  [[nodiscard]] bool empty() const noexcept { return nodes_.empty(); }
  [[nodiscard]] const GridSpec& spec() const noexcept { return spec_; }
  [[nodiscard]] const GridAxis& r_axis() const noexcept { return axes_[0]; }
  [[nodiscard]] const GridAxis& phi_axis() const noexcept { return axes_[1]; }
  [[nodiscard]] const GridAxis& z_axis() const noexcept { return axes_[2]; }
  [[nodiscard]] std::uint64_t geometry_hash() const noexcept { return geometry_hash_; }
  [[nodiscard]] std::size_t node_count() const noexcept { return nodes_.size() / 3; }
  /// Size of the node payload [bytes] (the file adds a small header and the checksum).
  [[nodiscard]] std::size_t payload_bytes() const noexcept { return nodes_.size() * sizeof(float); }
  /// World position of node (ir, iphi, iz).
  [[nodiscard]] Eigen::Vector3d node_position(std::uint32_t ir, std::uint32_t iphi,
                                              std::uint32_t iz) const noexcept;
  /// Stored value of node (ir, iphi, iz).
  [[nodiscard]] Eigen::Vector3d node_value(std::uint32_t ir, std::uint32_t iphi,
                                           std::uint32_t iz) const noexcept;

  /// Grid axes a spec produces (used by build and by the tests). Throws for a bad spec.
  static void make_axes(const GridSpec& spec, GridAxis& r, GridAxis& phi, GridAxis& z);

 private:
  [[nodiscard]] std::size_t index(std::uint32_t ir, std::uint32_t iphi,
                                  std::uint32_t iz) const noexcept {
    return (static_cast<std::size_t>(iphi) * axes_[0].count + ir) * axes_[2].count + iz;
  }

  void set_inverse_steps() noexcept;

  GridSpec spec_{};
  GridAxis axes_[3]{};          // r, phi, z
  double inv_step_[3]{};  // 1 / step per axis: the lookup multiplies instead of dividing
  std::uint64_t geometry_hash_ = 0;
  std::vector<float> nodes_;  // 3 per node
};

}  // namespace tau::comp
