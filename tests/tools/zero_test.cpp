// tau-cell zero (tools/tau-cell/zero.hpp): the drive counts behind a reported angle and the
// offsets that make them read as the reference pose, the one-line edit of the controller's
// TOML file (comments and every other line kept; refusals write nothing) and its command line.
#include "tau-cell/zero.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "tau-cell/request.hpp"
#include "tau/canopen/units.hpp"
#include "tau/cli/args.hpp"
#include "tau/service/config.hpp"

namespace {

using tau::canopen::AxisScale;
using tau::cell::ZeroError;

constexpr double kDeg = std::numbers::pi / 180.0;

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// The state a controller running with `scale` publishes for drives at `counts`, at rest.
tau_msg_RobotState state_at(const std::array<std::int32_t, 3>& counts,
                            const std::array<AxisScale, 3>& scale) {
  tau_msg_RobotState s{};
  s.mode = tau_msg_MODE_DISABLED;
  for (int i = 0; i < 3; ++i) {
    s.joint_actual_rad[i] = tau::canopen::to_rad(counts[i], scale[i]);
    s.drive_state[i] = 0x0250;  // Switch on disabled
  }
  return s;
}

TEST(Zero, TheCountsBehindAReportedAngleAreRecoveredAndTheNewOffsetReadsTheReference) {
  std::mt19937_64 rng(28'5);
  std::uniform_int_distribution<std::int32_t> offset(-400'000'000, 400'000'000);
  std::uniform_real_distribution<double> angle(-2.9, 2.9);
  std::uniform_real_distribution<double> cpr(1e5, 1.5e8 / std::numbers::pi);
  for (int k = 0; k < 10000; ++k) {
    const AxisScale old{cpr(rng), offset(rng)};
    const double theta = angle(rng);
    const std::int32_t counts = tau::canopen::to_counts(theta, old);
    const double reported = tau::canopen::to_rad(counts, old);
    ASSERT_EQ(tau::cell::raw_counts(reported, old), counts);
    const double reference = angle(rng) * 0.5;
    const AxisScale fresh{old.counts_per_rad,
                          tau::cell::zero_offset_for(counts, reference, old.counts_per_rad, 1)};
    // The drive where it is now reads as the reference pose, to within one count...
    EXPECT_NEAR(tau::canopen::to_rad(counts, fresh), reference, 0.5 / old.counts_per_rad);
    // ...and the controller commanding the reference pose sends the drive where it is.
    EXPECT_EQ(tau::canopen::to_counts(reference, fresh), counts);
  }
}

TEST(Zero, AnOffsetOutsideInt32IsRefused) {
  const double cpr = 1e7;
  EXPECT_THROW((void)tau::cell::zero_offset_for(2'100'000'000, -10.0, cpr, 2), ZeroError);
  try {
    (void)tau::cell::zero_offset_for(-2'100'000'000, 10.0, cpr, 3);
    FAIL();
  } catch (const ZeroError& e) {
    EXPECT_NE(std::string(e.what()).find("arm 3: the offset"), std::string::npos) << e.what();
  }
  EXPECT_EQ(tau::cell::zero_offset_for(2'000'000'000, -0.01, cpr, 1), 2'000'100'000);
}

TEST(Zero, TheOneLineIsEditedAndEveryOtherLineKept) {
  const std::string text = read_file(TAU_EXAMPLE_CONFIG);
  const std::string out = tau::cell::with_zero_offsets(text, {12345, -67, 2'000'000'000});
  const auto before = lines_of(text);
  const auto after = lines_of(out);
  ASSERT_EQ(before.size(), after.size());
  int changed = 0;
  for (std::size_t i = 0; i < before.size(); ++i) {
    if (before[i] == after[i]) continue;
    ++changed;
    EXPECT_EQ(before[i],
              "zero_offset_counts = [ 0, 0, 0 ]        # drive position at theta = 0, "
              "per arm");
    EXPECT_EQ(after[i],
              "zero_offset_counts = [ 12345, -67, 2000000000 ] # drive position at "
              "theta = 0, per arm");
  }
  EXPECT_EQ(changed, 1);
  // A short value keeps the comment in its column.
  const auto small = lines_of(tau::cell::with_zero_offsets(text, {1, 2, 3}));
  EXPECT_NE(std::find(small.begin(), small.end(),
                      "zero_offset_counts = [ 1, 2, 3 ]        # drive position at theta = 0, "
                      "per arm"),
            small.end());
}

TEST(Zero, TheKeyIsInsertedUnderDrivesOrADrivesSectionAppended) {
  EXPECT_EQ(tau::cell::with_zero_offsets("# top\n[can]\ninterface = 'vcan0'\n[drives]  # d\n"
                                         "nodes = [1, 2, 3]\n[loop]\nrate_hz = 500.0\n",
                                         {1, -2, 3}),
            "# top\n[can]\ninterface = 'vcan0'\n[drives]  # d\nzero_offset_counts = [ 1, -2, 3 ]\n"
            "nodes = [1, 2, 3]\n[loop]\nrate_hz = 500.0\n");
  EXPECT_EQ(tau::cell::with_zero_offsets("[can]\r\ninterface = 'vcan0'", {4, 5, 6}),
            "[can]\r\ninterface = 'vcan0'\n\n[drives]\nzero_offset_counts = [ 4, 5, 6 ]\n");
  // A zero_offset_counts of another section is not ours.
  EXPECT_EQ(tau::cell::with_zero_offsets("[drives]\n[x]\nzero_offset_counts = 1\n", {7, 8, 9}),
            "[drives]\nzero_offset_counts = [ 7, 8, 9 ]\n[x]\nzero_offset_counts = 1\n");
}

TEST(Zero, AKeyThatIsNotOneLineIsRefused) {
  for (const char* text :
       {"[drives]\nzero_offset_counts = [\n  0, 0, 0 ]\n",
        "[drives]\nzero_offset_counts = [0, 0, 0]\nzero_offset_counts = [1, "
        "1, 1]\n",
        "[drives]\nzero_offset_counts = 5\n", "[drives]\n\"zero_offset_counts\" = [0, 0, 0]\n"}) {
    EXPECT_THROW((void)tau::cell::with_zero_offsets(text, {1, 2, 3}), ZeroError) << text;
  }
}

class ZeroPlanTest : public ::testing::Test {
 protected:
  // The file the controller runs with: offsets 10, -20, 30 (counts_per_rad the default).
  std::string text_ = [] {
    std::string t = read_file(TAU_EXAMPLE_CONFIG);
    const std::string from = "zero_offset_counts = [ 0, 0, 0 ]";
    t.replace(t.find(from), from.size(), "zero_offset_counts = [ 10, -20, 30 ]");
    return t;
  }();
  tau::service::ServiceConfig config_ = tau::service::parse_config(text_, "controller.toml");
  std::array<AxisScale, 3> scale_{config_.master.drives[0].scale, config_.master.drives[1].scale,
                                  config_.master.drives[2].scale};
  // The arms, mounted 3, -4 and 5 degrees off the design's home pose, stand at that pose.
  std::array<std::int32_t, 3> counts_{tau::canopen::to_counts(3.0 * kDeg, scale_[0]),
                                      tau::canopen::to_counts(-4.0 * kDeg, scale_[1]),
                                      tau::canopen::to_counts(5.0 * kDeg, scale_[2])};
  std::vector<tau_msg_RobotState> samples(int n = tau::cell::kZeroSamples) const {
    return std::vector<tau_msg_RobotState>(static_cast<std::size_t>(n), state_at(counts_, scale_));
  }
  std::string refusal(const std::vector<tau_msg_RobotState>& s,
                      const std::array<double, 3>& pose = {}) const {
    try {
      (void)tau::cell::plan_zero("controller.toml", text_, s, pose);
    } catch (const ZeroError& e) {
      return e.what();
    }
    return "not refused";
  }
};

TEST_F(ZeroPlanTest, TheWrittenOffsetsMakeTheArmsReadTheReferencePose) {
  for (const std::array<double, 3>& pose :
       {std::array<double, 3>{0.0, 0.0, 0.0},
        std::array<double, 3>{20 * kDeg, 21 * kDeg, 19 * kDeg}}) {
    const tau::cell::ZeroPlan plan =
        tau::cell::plan_zero("controller.toml", text_, samples(), pose);
    EXPECT_EQ(plan.old_offsets, (std::array<std::int32_t, 3>{10, -20, 30}));
    const tau::service::ServiceConfig back =
        tau::service::parse_config(plan.text, "controller.toml");
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(plan.raw_counts[i], counts_[i]);
      const AxisScale& s = back.master.drives[i].scale;
      EXPECT_EQ(s.zero_offset_counts, plan.new_offsets[i]);
      EXPECT_NEAR(tau::canopen::to_rad(counts_[i], s), pose[i], 0.5 / s.counts_per_rad);
    }
    // Comments and every other line as they were.
    const auto a = lines_of(text_);
    const auto b = lines_of(plan.text);
    ASSERT_EQ(a.size(), b.size());
    int changed = 0;
    for (std::size_t i = 0; i < a.size(); ++i) changed += a[i] != b[i] ? 1 : 0;
    EXPECT_EQ(changed, 1);
  }
}

TEST_F(ZeroPlanTest, ARobotThatMayMoveOrHasNoValidPositionIsRefused) {
  auto s = samples();
  s[4].mode = tau_msg_MODE_MOVING;
  EXPECT_EQ(refusal(s), "the robot is moving: zero it at rest (disabled or holding)");
  s = samples();
  s[1].mode = tau_msg_MODE_ENABLING;
  EXPECT_EQ(refusal(s), "the robot is enabling: zero it at rest (disabled or holding)");
  s = samples();
  s[0].mode = tau_msg_MODE_HOLDING;  // holding is at rest
  EXPECT_EQ(refusal(s), "not refused");
  s[2].joint_actual_rad[1] = std::nan("");
  EXPECT_EQ(refusal(s), "arm 2: the drive reports no valid position");
  s = samples();
  s[3].drive_state[2] = 0x0000;  // Not ready to switch on: no position yet
  EXPECT_EQ(refusal(s),
            "arm 3: the drive reports no valid position (statusword 0x0000, not ready)");
  s = samples();
  s[3].drive_state[0] = 0x0218;  // Fault
  EXPECT_EQ(refusal(s),
            "arm 1: the drive is in Fault (statusword 0x0218): clear it (tau-cell "
            "reset) and zero again");
  s = samples();
  s[9].joint_actual_rad[0] += 2e-4;  // the arm drifts while it is read
  EXPECT_NE(refusal(s).find("arm 1 moved by"), std::string::npos);
  EXPECT_EQ(refusal({}), "no state sample");
}

TEST_F(ZeroPlanTest, APoseEnableWouldRefuseAndOffsetsThatWouldNotLoadAreRefused) {
  EXPECT_EQ(refusal(samples(), {0.0, 40 * kDeg, 0.0}),
            "the reference pose would be refused at ENABLE: actual joints outside the joint "
            "limits: check [drives] zero_offset_counts");
  // Drives far out: the offset fits int32 but +-pi rad of counts around it would not.
  auto s = samples();
  for (auto& x : s) x.joint_actual_rad[0] = 199.0;
  EXPECT_NE(refusal(s).find("the new offsets would not load: "), std::string::npos) << refusal(s);
}

TEST(Zero, ReplaceFileWritesTheWholeTextAndKeepsThePermissions) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("tau-zero-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "controller.toml").string();
  { std::ofstream(path) << "old\n"; }
  ::chmod(path.c_str(), 0640);
  const std::string link = (dir / "link.toml").string();
  std::filesystem::create_symlink(path, link);
  tau::cell::replace_file(link, "new\ntext\n");
  EXPECT_EQ(read_file(path), "new\ntext\n");
  EXPECT_TRUE(std::filesystem::is_symlink(link)) << "the link's target is replaced, not the link";
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640U);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir), {}), 2) << "no temp file left";
  EXPECT_THROW(tau::cell::replace_file((dir / "missing.toml").string(), "x"), ZeroError);
  std::filesystem::remove_all(dir);
}

TEST(Zero, TheCommandLineTakesThePoseInDegrees) {
  const auto r = tau::cell::parse_request({"zero", "/etc/tau/controller.toml"});
  EXPECT_EQ(r.verb, tau::cell::Verb::kZero);
  EXPECT_EQ(r.file, "/etc/tau/controller.toml");
  EXPECT_EQ(r.zero_pose_rad, (std::array<double, 3>{0.0, 0.0, 0.0}));
  EXPECT_FALSE(r.options.dry_run);
  EXPECT_TRUE(tau::cell::sends_nothing(r.verb)) << "a monitor's permissions are enough";
  const auto p =
      tau::cell::parse_request({"zero", "c.toml", "--pose-deg", "90,-45,1.5", "--dry-run"});
  EXPECT_DOUBLE_EQ(p.zero_pose_rad[0], std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(p.zero_pose_rad[1], -std::numbers::pi / 4);
  EXPECT_DOUBLE_EQ(p.zero_pose_rad[2], 1.5 * kDeg);
  EXPECT_TRUE(p.options.dry_run);
  for (const char* bad : {"1,2", "1,2,3,4", "a,b,c", "1,,3"}) {
    EXPECT_THROW((void)tau::cell::parse_request({"zero", "c.toml", "--pose-deg", bad}),
                 tau::cli::UsageError)
        << bad;
  }
  EXPECT_THROW((void)tau::cell::parse_request({"state", "--pose-deg", "0,0,0"}),
               tau::cli::UsageError);
  EXPECT_THROW((void)tau::cell::parse_request({"zero"}), tau::cli::UsageError);
}

}  // namespace
