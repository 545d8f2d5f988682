#include <gtest/gtest.h>

#include <set>
#include <string>

#include "tau/kin/params.hpp"

namespace {

using namespace tau::kin;

TEST(KinParams, SixtyThreeUniqueNamesInTheDesignNoteOrder) {
  const auto& names = param_names();
  ASSERT_EQ(names.size(), 63u);
  EXPECT_EQ(std::set<std::string_view>(names.begin(), names.end()).size(), 63u);
  // Rebuild the order of kinematics.md §3 independently.
  std::size_t i = 0;
  for (int arm = 1; arm <= 3; ++arm) {
    for (const char* k : {"bx", "by", "bz", "brx", "bry", "off"}) {
      EXPECT_EQ(names[i++], "arm" + std::to_string(arm) + "." + k);
    }
  }
  for (int link = 1; link <= 6; ++link) {
    for (const char* k : {"ux", "uy", "uz", "wx", "wy", "wz", "L"}) {
      EXPECT_EQ(names[i++], "link" + std::to_string(link) + "." + k);
    }
  }
  for (const char* k : {"tcp.x", "tcp.y", "tcp.z"}) EXPECT_EQ(names[i++], k);
}

TEST(KinParams, LookupByNameIsTheInverseOfTheOrder) {
  for (int i = 0; i < kNumParams; ++i) {
    const std::optional<int> index = param_index(param_name(i));
    ASSERT_TRUE(index.has_value()) << param_name(i);
    EXPECT_EQ(*index, i);
  }
  EXPECT_FALSE(param_index("link7.L").has_value());
  EXPECT_FALSE(param_index("link1.l").has_value());
  EXPECT_FALSE(param_index("").has_value());
  EXPECT_TRUE(param_name(63).empty());
  EXPECT_TRUE(param_name(-1).empty());
}

TEST(KinParams, IndexHelpersAndAngleFlags) {
  EXPECT_EQ(param_name(arm_index(2, ArmParam::kBrx)), "arm2.brx");
  EXPECT_EQ(param_name(link_index(4, LinkParam::kWy)), "link4.wy");
  EXPECT_EQ(param_name(tcp_index(1)), "tcp.y");
  EXPECT_EQ(arm_of_link(3), 1);
  EXPECT_EQ(arm_of_link(5), 2);
  EXPECT_EQ(arm_of_link(6), 3);
  int angles = 0;
  for (int i = 0; i < kNumParams; ++i) {
    const std::string_view n = param_name(i);
    const bool expect = n.ends_with(".brx") || n.ends_with(".bry") || n.ends_with(".off");
    EXPECT_EQ(param_is_angle(i), expect) << n;
    angles += expect ? 1 : 0;
  }
  EXPECT_EQ(angles, 9);
}

}  // namespace
