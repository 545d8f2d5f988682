#pragma once
// The 63 geometric parameters g: names and order are part of the product (kinematics.md §3).
//   index  0..17: arm{i}.bx by bz brx bry off           (i = 1..3, 6 each)
//   index 18..59: link{j}.ux uy uz wx wy wz L           (j = 1..6, 7 each)
//   index 60..62: tcp.x tcp.y tcp.z
// Lengths in m, angles (brx, bry, off) in rad.
#include <array>
#include <optional>
#include <string_view>

#include "tau/kin/types.hpp"

namespace tau::kin {

/// Per-arm parameter slots (offset inside an arm's block of 6).
enum class ArmParam : int { kBx = 0, kBy, kBz, kBrx, kBry, kOff };
/// Per-link parameter slots (offset inside a link's block of 7).
enum class LinkParam : int { kUx = 0, kUy, kUz, kWx, kWy, kWz, kL };

inline constexpr int kNumArms = 3;
inline constexpr int kNumLinks = 6;
inline constexpr int kArmBlock = 0;    ///< first arm parameter index
inline constexpr int kLinkBlock = 18;  ///< first link parameter index
inline constexpr int kTcpBlock = 60;   ///< first TCP parameter index (tcp.x)

/// Index of arm parameter; arm is 1-based (1..3) like the names.
[[nodiscard]] constexpr int arm_index(int arm, ArmParam p) noexcept {
  return kArmBlock + (arm - 1) * 6 + static_cast<int>(p);
}
/// Index of link parameter; link is 1-based (1..6) like the names.
[[nodiscard]] constexpr int link_index(int link, LinkParam p) noexcept {
  return kLinkBlock + (link - 1) * 7 + static_cast<int>(p);
}
/// Index of tcp.x (axis 0), tcp.y (1), tcp.z (2).
[[nodiscard]] constexpr int tcp_index(int axis) noexcept { return kTcpBlock + axis; }

/// The arm (1..3) that carries link j (1..6): links 1-3 arm 1, links 4-5 arm 2, link 6 arm 3.
[[nodiscard]] constexpr int arm_of_link(int link) noexcept {
  return link <= 3 ? 1 : (link <= 5 ? 2 : 3);
}

/// All 63 names in order ("arm1.bx", ..., "link6.L", "tcp.z").
[[nodiscard]] const std::array<std::string_view, kNumParams>& param_names() noexcept;
/// Name of parameter index (0..62).
[[nodiscard]] std::string_view param_name(int index) noexcept;
/// Index of a parameter by its exact name, or nullopt when unknown.
[[nodiscard]] std::optional<int> param_index(std::string_view name) noexcept;
/// True for the angular parameters (brx, bry, off) [rad]; the rest are lengths [m].
[[nodiscard]] bool param_is_angle(int index) noexcept;

}  // namespace tau::kin
