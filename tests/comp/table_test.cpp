// Generic tests of the compensation table: interpolation, file format, refusal of bad files,
// real-time lookup. The kinematics-backed accuracy tests are in compensation_test.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "tau/comp/table.hpp"
#include "tau/kin/hash.hpp"

namespace {

using tau::comp::GridSpec;
using tau::comp::LookupResult;
using tau::comp::Table;

GridSpec small_spec() {
  GridSpec s;
  s.r_min_m = 1.2;
  s.r_max_m = 1.5;
  s.phi_min_rad = -0.4;
  s.phi_max_rad = 0.5;
  s.z_min_m = -0.2;
  s.z_max_m = 0.2;
  s.spacing_m = 0.05;
  return s;
}

void cyl(const Eigen::Vector3d& x, double& r, double& phi, double& z) {
  r = std::hypot(x.x(), x.y());
  phi = std::atan2(x.y(), x.x());
  z = x.z();
}

// Quadratic in (r, phi, z): Catmull–Rom reproduces it exactly.
Eigen::Vector3d quadratic(const Eigen::Vector3d& x) {
  double r, p, z;
  cyl(x, r, p, z);
  return {1e-3 * (r * r - 2.0 * r * p + 0.3 * z), 2e-3 * (p * p + z * z - r * z),
          -1e-3 * (0.5 + r * p * 0 + p * z + 3.0 * r)};
}

// Smooth and not polynomial, with a curvature like a joint correction (mrad, metres).
Eigen::Vector3d smooth(const Eigen::Vector3d& x) {
  double r, p, z;
  cyl(x, r, p, z);
  return {1e-3 * std::sin(2.0 * r + p) * std::cos(z), 1e-3 * std::exp(0.5 * z) * std::cos(p),
          1e-3 * std::sin(3.0 * z) * r};
}

Eigen::Vector3d random_point(const GridSpec& s, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double r = s.r_min_m + u(rng) * (s.r_max_m - s.r_min_m);
  const double p = s.phi_min_rad + u(rng) * (s.phi_max_rad - s.phi_min_rad);
  const double z = s.z_min_m + u(rng) * (s.z_max_m - s.z_min_m);
  return {r * std::cos(p), r * std::sin(p), z};
}

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "/tau_table_test_" + name + ".bin";
}

std::vector<char> slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void spit(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string load_error(const std::string& path, std::uint64_t hash) {
  try {
    (void)Table::load(path, hash);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(CompTable, AxesCoverTheBoxWithOneGhostNodeEachSide) {
  tau::comp::GridAxis r, p, z;
  Table::make_axes(small_spec(), r, p, z);
  EXPECT_EQ(r.count, 6U + 3U);  // 0.3 m / 0.05 m = 6 cells
  EXPECT_NEAR(r.origin + r.step, 1.2, 1e-12);
  EXPECT_NEAR(r.origin + (r.count - 2) * r.step, 1.5, 1e-12);
  EXPECT_NEAR(z.origin + (z.count - 2) * z.step, 0.2, 1e-12);
  EXPECT_LE(p.step * 1.5, 0.05 + 1e-12);  // arc spacing at r_max no larger than asked
  EXPECT_NEAR(p.origin + p.step, -0.4, 1e-12);
}

TEST(CompTable, RejectsBadSpecs) {
  GridSpec s = small_spec();
  s.spacing_m = 0.0;
  EXPECT_THROW((void)Table::build(s, 1, quadratic, 1), std::invalid_argument);
  s = small_spec();
  s.r_max_m = s.r_min_m;
  EXPECT_THROW((void)Table::build(s, 1, quadratic, 1), std::invalid_argument);
  s = small_spec();
  s.phi_min_rad = -std::numbers::pi;
  EXPECT_THROW((void)Table::build(s, 1, quadratic, 1), std::invalid_argument);
  s = small_spec();
  s.spacing_m = 0.001;  // far more than 16 MB
  EXPECT_THROW((void)Table::build(s, 1, quadratic, 1), std::invalid_argument);
}

TEST(CompTable, ReproducesQuadraticFieldsToStoragePrecision) {
  const Table sut = Table::build(small_spec(), 7, quadratic, 2);
  std::mt19937_64 rng(1);
  double worst = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d x = random_point(small_spec(), rng);
    Eigen::Vector3d v;
    ASSERT_EQ(sut.lookup(x, v), LookupResult::kOk);
    worst = std::max(worst, (v - quadratic(x)).cwiseAbs().maxCoeff());
  }
  // Catmull–Rom reproduces quadratics exactly; what is left is float32 arithmetic: the nodes'
  // rounding and the float sum over the stencil's 16 rows (|f| < 6e-3 here, ulp 4.7e-10;
  // measured 1.3e-9, under 3 ulp). A wrong weight or index costs ~1e-4.
  EXPECT_LT(worst, 2e-9);
}

TEST(CompTable, TricubicIsFarMoreAccurateThanTheNodeSpacingSuggests) {
  GridSpec fine = small_spec();
  fine.spacing_m = 0.025;
  const Table coarse_table = Table::build(small_spec(), 7, smooth, 2);
  const Table fine_table = Table::build(fine, 7, smooth, 2);
  std::mt19937_64 rng(2);
  double err_coarse = 0.0;
  double err_fine = 0.0;
  for (int i = 0; i < 3000; ++i) {
    const Eigen::Vector3d x = random_point(small_spec(), rng);
    Eigen::Vector3d a, b;
    ASSERT_EQ(coarse_table.lookup(x, a), LookupResult::kOk);
    ASSERT_EQ(fine_table.lookup(x, b), LookupResult::kOk);
    err_coarse = std::max(err_coarse, (a - smooth(x)).norm());
    err_fine = std::max(err_fine, (b - smooth(x)).norm());
  }
  EXPECT_LT(err_coarse, 1e-7);  // 1e-3 amplitude field: relative 1e-4 at 50 mm
  // Third-order convergence: halving the spacing divides the error by about 8 (at least 5).
  EXPECT_LT(err_fine * 5.0, err_coarse);
}

TEST(CompTable, NodesHoldTheFieldAndBuildIsThreadIndependent) {
  const Table one = Table::build(small_spec(), 7, smooth, 1);
  const Table two = Table::build(small_spec(), 7, smooth, 2);
  ASSERT_EQ(one.node_count(), two.node_count());
  for (std::uint32_t ip = 0; ip < one.phi_axis().count; ++ip)
    for (std::uint32_t ir = 0; ir < one.r_axis().count; ++ir)
      for (std::uint32_t iz = 0; iz < one.z_axis().count; ++iz) {
        ASSERT_EQ(one.node_value(ir, ip, iz), two.node_value(ir, ip, iz));
        const Eigen::Vector3d f = smooth(one.node_position(ir, ip, iz));
        ASSERT_EQ(one.node_value(ir, ip, iz), f.cast<float>().cast<double>());
      }
}

TEST(CompTable, OutsideTheBoxIsReported) {
  const Table sut = Table::build(small_spec(), 7, quadratic, 2);
  Eigen::Vector3d v(1, 1, 1);
  EXPECT_EQ(sut.lookup(Eigen::Vector3d(1.6, 0.0, 0.0), v), LookupResult::kOutside);
  EXPECT_EQ(v, Eigen::Vector3d::Zero());
  EXPECT_EQ(sut.lookup(Eigen::Vector3d(1.3, 0.0, 0.25), v), LookupResult::kOutside);
  EXPECT_EQ(sut.lookup(Eigen::Vector3d(0.0, 1.3, 0.0), v), LookupResult::kOutside);
  EXPECT_EQ(sut.lookup(Eigen::Vector3d(std::nan(""), 0.0, 0.0), v), LookupResult::kOutside);
  // The box surface is inside.
  EXPECT_EQ(sut.lookup(Eigen::Vector3d(1.5, 0.0, 0.2), v), LookupResult::kOk);
  EXPECT_EQ(sut.lookup(Eigen::Vector3d(1.2, 0.0, -0.2), v), LookupResult::kOk);
  const Table empty;
  EXPECT_EQ(empty.lookup(Eigen::Vector3d(1.3, 0.0, 0.0), v), LookupResult::kOutside);
}

TEST(CompTable, SaveLoadRoundTripsExactly) {
  const Table built = Table::build(small_spec(), 0x1234, smooth, 2);
  const std::string path = temp_path("roundtrip");
  built.save(path);
  const Table sut = Table::load(path, 0x1234);
  EXPECT_EQ(sut.geometry_hash(), 0x1234U);
  EXPECT_EQ(sut.node_count(), built.node_count());
  std::mt19937_64 rng(3);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d x = random_point(small_spec(), rng);
    Eigen::Vector3d a, b;
    ASSERT_EQ(built.lookup(x, a), LookupResult::kOk);
    ASSERT_EQ(sut.lookup(x, b), LookupResult::kOk);
    EXPECT_EQ(a, b);
  }
  std::remove(path.c_str());
}

TEST(CompTable, RefusesCorruptTruncatedForeignAndMismatchedFiles) {
  const Table built = Table::build(small_spec(), 0xabcdef, smooth, 2);
  const std::string path = temp_path("bad");
  built.save(path);
  const std::vector<char> good = slurp(path);
  ASSERT_GT(good.size(), 200U);

  // A geometry with another hash.
  EXPECT_NE(load_error(path, 0xabcdee).find("built for geometry 0xabcdef"), std::string::npos);
  EXPECT_NE(load_error(path, 0xabcdee).find("rebuild"), std::string::npos);

  // One flipped bit in the payload, and one in the header.
  for (std::size_t at : {good.size() / 2, std::size_t{40}}) {
    std::vector<char> bad = good;
    bad[at] = static_cast<char>(bad[at] ^ 0x10);
    spit(path, bad);
    EXPECT_NE(load_error(path, 0xabcdef).find("checksum mismatch"), std::string::npos) << at;
  }
  // Truncated in the payload and in the header.
  for (std::size_t keep : {good.size() - 1, good.size() / 2, std::size_t{30}}) {
    spit(path, std::vector<char>(good.begin(), good.begin() + static_cast<long>(keep)));
    EXPECT_NE(load_error(path, 0xabcdef).find("truncated"), std::string::npos) << keep;
  }
  // Trailing garbage.
  std::vector<char> longer = good;
  longer.push_back('x');
  spit(path, longer);
  EXPECT_NE(load_error(path, 0xabcdef).find("unexpected bytes"), std::string::npos);
  // Not a table at all, and an unknown version.
  spit(path, std::vector<char>{'h', 'e', 'l', 'l', 'o'});
  EXPECT_NE(load_error(path, 0xabcdef).find("bad magic"), std::string::npos);
  std::vector<char> v2 = good;
  v2[8] = 2;
  spit(path, v2);
  EXPECT_NE(load_error(path, 0xabcdef).find("version 2"), std::string::npos);
  // Missing file.
  std::remove(path.c_str());
  EXPECT_NE(load_error(path, 0xabcdef).find("cannot open"), std::string::npos);
}

// A header the checksum vouches for but load() cannot use: each field edited and the file
// resealed with a fresh checksum (what a writer with another idea of the format would make).
TEST(CompTable, RefusesSealedFilesWithAnUnusableHeader) {
  const Table built = Table::build(small_spec(), 0xabcdef, smooth, 2);
  const std::string path = temp_path("sealed");
  built.save(path);
  const std::vector<char> good = slurp(path);
  // Offsets in the header (Table::save): axes from 24 (r origin, step, count, pad), box and
  // spacings from 96 (spacing_m at 144), components 176, value type 180, payload from 192.
  const auto sealed = [&](std::size_t at, auto value) {
    std::vector<char> bytes = good;
    std::memcpy(bytes.data() + at, &value, sizeof value);
    const std::uint64_t sum = tau::kin::fnv1a64(bytes.data(), bytes.size() - sizeof sum);
    std::memcpy(bytes.data() + bytes.size() - sizeof sum, &sum, sizeof sum);
    spit(path, bytes);
    return load_error(path, 0xabcdef);
  };
  EXPECT_EQ(sealed(0, good[0]), "");  // the unedited file, resealed, loads
  EXPECT_NE(sealed(12, std::uint32_t{100}).find("corrupt header (header size 100)"),
            std::string::npos);
  EXPECT_NE(sealed(144, -0.05).find(": invalid grid: compensation table: spacing must be > 0"),
            std::string::npos);
  double origin = 0.0;
  std::memcpy(&origin, good.data() + 24, sizeof origin);
  EXPECT_NE(sealed(24, origin + 1e-6).find("header and payload disagree"), std::string::npos);
  EXPECT_NE(sealed(176, std::uint32_t{4}).find("header and payload disagree"), std::string::npos);
  EXPECT_NE(sealed(180, std::uint32_t{1}).find("header and payload disagree"), std::string::npos);
  EXPECT_NE(sealed(192 + 5 * sizeof(float), std::numeric_limits<float>::quiet_NaN())
                .find("node value at byte offset 212 is not finite; rebuild it"),
            std::string::npos);
  std::remove(path.c_str());
}

TEST(CompTable, LookupDoesNotAllocate) {
  const Table sut = Table::build(small_spec(), 7, smooth, 2);
  std::mt19937_64 rng(4);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 1000; ++i) points.push_back(random_point(small_spec(), rng));
  points.emplace_back(5.0, 0.0, 0.0);  // the outside path too
  double sum = 0.0;
  tau::test::AllocationCounter counter;
  for (const Eigen::Vector3d& x : points) {
    Eigen::Vector3d v;
    (void)sut.lookup(x, v);
    sum += v.x();
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
