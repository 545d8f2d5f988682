#include "tau/kin/hash.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <string_view>

#include "tau/kin/geometry.hpp"

namespace {

using tau::kin::fnv1a64;

std::uint64_t hash_of(std::string_view s) {
  return fnv1a64(s.data(), s.size());
}

TEST(KinFnv1a64, PublishedTestVectors) {
  EXPECT_EQ(hash_of(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(hash_of("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(hash_of("foobar"), 0x85944171f73967e8ULL);
}

TEST(KinFnv1a64, SeedContinuesTheHash) {
  const std::string_view whole = "foobar";
  const std::uint64_t sut = fnv1a64(whole.data() + 3, 3, fnv1a64(whole.data(), 3));
  EXPECT_EQ(sut, hash_of(whole));
}

// Tables already written carry this value (computed before the hash moved to kin/hash.hpp);
// it must not change with the implementation.
TEST(KinFnv1a64, GeometryHashOfTheReferenceIsStable) {
  EXPECT_EQ(tau::kin::geometry_hash(tau::kin::reference_geometry()), 0x5b6e9ec54fe62e4aULL);
}

}  // namespace
