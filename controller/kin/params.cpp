// Parameter names and order (kinematics.md §3) and Status strings.
#include "tau/kin/params.hpp"

#include <string_view>

namespace tau::kin {
namespace {

constexpr std::array<std::string_view, kNumParams> kNames = {
    "arm1.bx",  "arm1.by",  "arm1.bz",  "arm1.brx", "arm1.bry", "arm1.off",
    "arm2.bx",  "arm2.by",  "arm2.bz",  "arm2.brx", "arm2.bry", "arm2.off",
    "arm3.bx",  "arm3.by",  "arm3.bz",  "arm3.brx", "arm3.bry", "arm3.off",
    "link1.ux", "link1.uy", "link1.uz", "link1.wx", "link1.wy", "link1.wz", "link1.L",
    "link2.ux", "link2.uy", "link2.uz", "link2.wx", "link2.wy", "link2.wz", "link2.L",
    "link3.ux", "link3.uy", "link3.uz", "link3.wx", "link3.wy", "link3.wz", "link3.L",
    "link4.ux", "link4.uy", "link4.uz", "link4.wx", "link4.wy", "link4.wz", "link4.L",
    "link5.ux", "link5.uy", "link5.uz", "link5.wx", "link5.wy", "link5.wz", "link5.L",
    "link6.ux", "link6.uy", "link6.uz", "link6.wx", "link6.wy", "link6.wz", "link6.L",
    "tcp.x",    "tcp.y",    "tcp.z",
};

// The table above and the index helpers must agree.
static_assert(kNames[arm_index(2, ArmParam::kBz)] == "arm2.bz");
static_assert(kNames[arm_index(3, ArmParam::kOff)] == "arm3.off");
static_assert(kNames[link_index(1, LinkParam::kUx)] == "link1.ux");
static_assert(kNames[link_index(6, LinkParam::kL)] == "link6.L");
static_assert(kNames[tcp_index(2)] == "tcp.z");

}  // namespace

const std::array<std::string_view, kNumParams>& param_names() noexcept { return kNames; }

std::string_view param_name(int index) noexcept {
  if (index < 0 || index >= kNumParams) return {};
  return kNames[static_cast<std::size_t>(index)];
}

std::optional<int> param_index(std::string_view name) noexcept {
  for (int i = 0; i < kNumParams; ++i) {
    if (kNames[static_cast<std::size_t>(i)] == name) return i;
  }
  return std::nullopt;
}

bool param_is_angle(int index) noexcept {
  if (index < kArmBlock || index >= kLinkBlock) return false;
  const int slot = (index - kArmBlock) % 6;
  return slot == static_cast<int>(ArmParam::kBrx) || slot == static_cast<int>(ArmParam::kBry) ||
         slot == static_cast<int>(ArmParam::kOff);
}

const char* to_string(Status status) noexcept {
  switch (status) {
    case Status::kOk: return "ok";
    case Status::kUnreachable: return "unreachable";
    case Status::kOutsideJointLimits: return "outside the joint limits";
    case Status::kSingular: return "singular configuration";
    case Status::kNoConvergence: return "no convergence";
    case Status::kInvalidInput: return "invalid (non-finite) input";
  }
  return "unknown status";
}

}  // namespace tau::kin
