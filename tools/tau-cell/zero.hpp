#pragma once
// tau-cell zero: the arms' zero offsets from a known reference pose (README "Homing and zero
// offsets"). The state reports joint angles the controller converted with the offsets it
// started with (canopen::to_rad); the drives' raw counts behind them are recovered exactly,
// the offsets that make those counts read as the reference pose computed, and the one line
// `[drives] zero_offset_counts` of the controller's TOML file rewritten, the rest of the file
// (comments included) byte for byte as it was. Pure but for replace_file(): no DDS traffic, so
// tests/tools/tau_cell_test.cpp checks it.
#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "tau/canopen/units.hpp"
#include "tau/dds/dds.hpp"

namespace tau::cell {

/// A refusal: what() is the one line tau-cell prints; nothing was written.
class ZeroError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// State samples averaged for one reading (at 50 Hz: 0.2 s).
inline constexpr int kZeroSamples = 10;
/// An arm whose samples spread more than this [rad] is moving: refused.
inline constexpr double kZeroMaxSpreadRad = 1e-4;

/// The drive position [counts] behind a reported angle: the inverse of canopen::to_rad(),
/// round(theta_rad * counts_per_rad + zero_offset_counts), exact for every int32 count.
[[nodiscard]] std::int64_t raw_counts(double theta_rad, const canopen::AxisScale& scale) noexcept;
/// The offset that makes the drive position `raw` read as `theta_ref_rad` (canopen::to_counts'
/// formula solved for it: raw - round(theta_ref_rad * counts_per_rad)). Throws ZeroError when it
/// does not fit int32 (`arm` 1..3 names it).
[[nodiscard]] std::int32_t zero_offset_for(std::int64_t raw, double theta_ref_rad,
                                           double counts_per_rad, int arm);
/// Refuses (ZeroError) a sample of a robot that may move (mode neither disabled nor holding) or
/// whose drives report no valid position (a NaN angle, statusword Not ready to switch on, Fault
/// or Fault reaction active).
void check_zero_sample(const tau_msg_RobotState& state);
/// `text` with `[drives] zero_offset_counts` set to `offsets`: that one line's value replaced
/// (its comment kept in its column), or the key inserted under [drives] (a [drives] section
/// appended when there is none). Throws ZeroError when the key is there but not editable as one
/// line (given twice, an array over several lines, not an array).
[[nodiscard]] std::string with_zero_offsets(std::string_view text,
                                            const std::array<std::int32_t, 3>& offsets);

/// What `tau-cell zero` found and would write.
struct ZeroPlan {
  std::array<double, 3> read_rad{};          ///< the arms' angles as the controller reported them
  std::array<std::int64_t, 3> raw_counts{};  ///< the drive positions behind them
  std::array<std::int32_t, 3> old_offsets{};
  std::array<std::int32_t, 3> new_offsets{};
  std::string text;  ///< the configuration file with the new offsets
};

/// The plan for configuration `text` (read from `path`, used in messages), state `samples`
/// taken at rest and the reference pose `pose_rad` [rad]: every sample checked, the arms still
/// (spread within kZeroMaxSpreadRad), the pose one ENABLE accepts (loop::check_actual_pose), the
/// new text parsed back to the same configuration but for the offsets. Throws ZeroError.
[[nodiscard]] ZeroPlan plan_zero(const std::string& path, std::string_view text,
                                 const std::vector<tau_msg_RobotState>& samples,
                                 const std::array<double, 3>& pose_rad);

/// Writes `text` to `path` (the target of a symlink) through a temporary file in its directory
/// and a rename, with the file's permissions: readers see the old file or the new, never half.
/// Throws ZeroError.
void replace_file(const std::string& path, const std::string& text);

}  // namespace tau::cell
