#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>

#include "tau/kin/geometry.hpp"
#include "tau/kin/params.hpp"

namespace {

using namespace tau::kin;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

double nominal(const Geometry& g, const char* name) { return g.nominal[*param_index(name)]; }

// Replaces the first occurrence of `from` (must exist) in the reference text.
std::string edited(const std::string& from, const std::string& to) {
  std::string text(reference_geometry_toml());
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// Line number (1-based) of the first occurrence of `needle` in text.
int line_of(const std::string& text, const std::string& needle) {
  const std::size_t at = text.find(needle);
  EXPECT_NE(at, std::string::npos) << needle;
  int line = 1;
  for (std::size_t i = 0; i < at && i < text.size(); ++i) line += text[i] == '\n' ? 1 : 0;
  return line;
}

// Parses text and returns the error message ("" when it loaded).
std::string error_of(const std::string& text) {
  try {
    (void)parse_geometry(text, "geo.toml");
  } catch (const GeometryError& e) {
    return e.what();
  }
  return "";
}

TEST(KinGeometry, EmbeddedReferenceIsTheShippedFile) {
  EXPECT_EQ(std::string(reference_geometry_toml()), read_file(TAU_REF_TOML_PATH));
}

TEST(KinGeometry, ReferenceMatchesDesignNoteSection8) {
  const Geometry& sut = reference_geometry();
  EXPECT_EQ(sut.name, "tau-ref-1");
  EXPECT_EQ(nominal(sut, "arm1.bz"), 0.55);
  EXPECT_EQ(nominal(sut, "arm2.bz"), 0.18);
  EXPECT_EQ(nominal(sut, "arm3.bz"), 0.24);
  EXPECT_EQ(nominal(sut, "tcp.z"), -0.2);
  EXPECT_EQ(nominal(sut, "link1.ux"), 0.566);
  EXPECT_EQ(nominal(sut, "link3.wy"), -0.273);
  EXPECT_EQ(nominal(sut, "link5.wz"), -0.179);
  EXPECT_EQ(nominal(sut, "link6.L"), 1.042);
  EXPECT_EQ(nominal(sut, "link4.L"), 1.212);
  EXPECT_TRUE(sut.errors.isZero(0.0));
  EXPECT_EQ(sut.branches[0], Branch::kPlus);
  EXPECT_EQ(sut.branches[1], Branch::kMinus);
  EXPECT_EQ(sut.branches[2], Branch::kPlus);
  EXPECT_EQ(sut.assembly_mode, AssemblyMode::kPlateBelow);
  EXPECT_NEAR(sut.limits.theta_max_rad, 170.0 * std::numbers::pi / 180.0, 1e-15);
  EXPECT_NEAR(sut.limits.theta_min_rad, -170.0 * std::numbers::pi / 180.0, 1e-15);
  EXPECT_NEAR(sut.limits.relative_max_rad, 25.0 * std::numbers::pi / 180.0, 1e-15);
  EXPECT_EQ(sut.workspace.radius_min_m, 1.20);
  EXPECT_EQ(sut.workspace.radius_max_m, 1.50);
  EXPECT_EQ(sut.workspace.z_min_m, -0.20);
  EXPECT_NEAR(sut.workspace.azimuth_max_rad, 150.0 * std::numbers::pi / 180.0, 1e-15);
  EXPECT_NO_THROW(validate(sut));
  EXPECT_NO_THROW((void)load_geometry(TAU_REF_TOML_PATH));
}

TEST(KinGeometry, SaveLoadRoundTripIsExactWithErrors) {
  Geometry sut = reference_geometry();
  sut.name = "calibrated \"cell 7\"";
  sut.add_error("link1.L", 1.2345678901234567e-4);
  sut.add_error("arm2.brx", -3.3e-5);
  sut.add_error("tcp.x", 1e-7);
  sut.limits.relative_min_rad = -0.3;  // not a round number of degrees
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("tau_kin_roundtrip_" + std::to_string(::getpid()) + ".toml");
  save_geometry(sut, file, "written by the round-trip test");
  const Geometry back = load_geometry(file);
  std::filesystem::remove(file);
  EXPECT_EQ(back.name, sut.name);
  for (int i = 0; i < kNumParams; ++i) {
    EXPECT_EQ(back.nominal[i], sut.nominal[i]) << param_name(i);
    EXPECT_EQ(back.errors[i], sut.errors[i]) << param_name(i);
  }
  EXPECT_EQ(back.limits.relative_min_rad, sut.limits.relative_min_rad);
  EXPECT_EQ(geometry_hash(back), geometry_hash(sut));
  EXPECT_NE(geometry_hash(back), geometry_hash(reference_geometry()));
}

TEST(KinGeometry, ErrorsMayBreakTheParallelConditions) {
  const std::string text =
      std::string(reference_geometry_toml()) + "\n[errors]\nlink2.ux = 0.001\nlink5.wx = -0.002\n";
  const Geometry sut = parse_geometry(text, "geo.toml");
  EXPECT_EQ(sut.errors[*param_index("link2.ux")], 0.001);
  EXPECT_EQ(sut.errors[*param_index("link5.wx")], -0.002);
}

TEST(KinGeometry, IntegersAndDottedKeysAreAccepted) {
  std::string text(reference_geometry_toml());
  text.replace(text.find("bx = 0.0"), 8, "bx = 0");
  text += "\n[errors]\n\"link3.L\" = 2e-4\ntcp.z = -1\n";
  const Geometry sut = parse_geometry(text, "geo.toml");
  EXPECT_EQ(sut.nominal[*param_index("arm1.bx")], 0.0);
  EXPECT_EQ(sut.errors[*param_index("link3.L")], 2e-4);
  EXPECT_EQ(sut.errors[*param_index("tcp.z")], -1.0);
}

TEST(KinGeometry, AddErrorRejectsUnknownNames) {
  Geometry sut = reference_geometry();
  sut.add_error("link3.L", 0.5e-3);
  sut.add_error("link3.L", 0.5e-3);
  EXPECT_DOUBLE_EQ(sut.errors[*param_index("link3.L")], 1e-3);
  EXPECT_THROW(sut.add_error("link7.L", 1e-3), GeometryError);
  EXPECT_THROW(sut.add_error("link3.L", std::nan("")), GeometryError);
}

struct LoaderCase {
  const char* what;
  std::string from, to;      // edit of the reference text
  std::string line_needle;   // text on the expected line ("" = expect no line number)
  std::string reason;        // substring of the message
};

void PrintTo(const LoaderCase& c, std::ostream* os) { *os << c.what; }

class KinLoaderError : public ::testing::TestWithParam<LoaderCase> {};

TEST_P(KinLoaderError, NamesFileLineAndReason) {
  const LoaderCase& c = GetParam();
  const std::string text = edited(c.from, c.to);
  const std::string message = error_of(text);
  ASSERT_FALSE(message.empty()) << c.what << ": loaded although it should not";
  if (!c.line_needle.empty()) {
    EXPECT_EQ(message.rfind("geo.toml:" + std::to_string(line_of(text, c.line_needle)) + ": ", 0), 0u)
        << message;
  } else {
    EXPECT_EQ(message.rfind("geo.toml", 0), 0u) << message;
  }
  EXPECT_NE(message.find(c.reason), std::string::npos) << message;
}

INSTANTIATE_TEST_SUITE_P(
    KinGeometry, KinLoaderError,
    ::testing::Values(
        LoaderCase{"unknown parameter", "[design.link6]\n", "[design.link6]\nfoo = 1.0\n",
                   "foo = 1.0", "unknown parameter 'link6.foo'"},
        LoaderCase{"unknown item", "[design.tcp]\n", "[design.link7]\nL = 1.0\n[design.tcp]\n",
                   "L = 1.0\n[design.tcp]", "unknown parameter 'link7.L'"},
        LoaderCase{"unknown error name", "\n[mode]\n", "\n[errors]\nlink9.L = 1e-3\n[mode]\n",
                   "link9.L", "unknown parameter 'link9.L' in [errors]"},
        LoaderCase{"missing parameter", "wz = 0.300\n", "", "", "missing 1 parameter: link6.wz"},
        LoaderCase{"duplicate parameter", "name = \"tau-ref-1\"\n",
                   "name = \"tau-ref-1\"\n[design]\n\"link1.L\" = 1.124\n", "\"link1.L\" = 1.124",
                   "'link1.L' given twice"},
        LoaderCase{"nan", "uy = 0.464", "uy = nan", "uy = nan", "must be a finite number"},
        LoaderCase{"inf", "L = 1.042", "L = inf", "L = inf", "must be a finite number"},
        LoaderCase{"not a number", "uz = 0.112", "uz = \"0.112\"", "uz = \"0.112\"", "must be a number"},
        LoaderCase{"zero-length link", "L = 1.042", "L = 0.0", "L = 0.0", "link length must be > 0"},
        LoaderCase{"zero-length real link", "\n[mode]\n", "\n[errors]\nlink6.L = -1.042\n[mode]\n",
                   "link6.L = -1.042", "link length must be > 0"},
        LoaderCase{"arm-1 links not parallel", "ux = 0.426", "ux = 0.427", "ux = 0.427",
                   "links of arm 1 must be parallel"},
        LoaderCase{"arm-1 links unequal", "wz = 0.249\nL = 1.124", "wz = 0.249\nL = 1.125",
                   "L = 1.125", "links of arm 1 must be equally long"},
        LoaderCase{"arm-2 not vertical", "wx = 0.161\nwy = 0.264\nwz = -0.179",
                   "wx = 0.162\nwy = 0.264\nwz = -0.179", "wx = 0.162", "u4 - u5 = w4 - w5 vertical"},
        LoaderCase{"arm-2 unequal heights", "wz = -0.179", "wz = -0.180", "wz = -0.180",
                   "u4 - u5 = w4 - w5 vertical"},
        LoaderCase{"arm-2 links unequal", "wz = -0.179\nL = 1.212", "wz = -0.179\nL = 1.213",
                   "L = 1.213", "links of arm 2 must be equally long"},
        LoaderCase{"design arm axis off the column", "bz = 0.18\nbrx = 0.0", "bz = 0.18\nbrx = 0.01",
                   "brx = 0.01", "arm axes lie on the column"},
        LoaderCase{"bad branch", "branches = [\"+\", \"-\", \"+\"]\n", "branches = [\"+\", \"x\", \"+\"]\n", "\"x\"",
                   "must be \"+\" or \"-\""},
        LoaderCase{"bad assembly", "\"plate-below\"\n", "\"plate-sideways\"\n", "plate-sideways",
                   "plate-below"},
        LoaderCase{"bad limits", "[-170.0, 170.0]", "[170.0, -170.0]", "[170.0, -170.0]", "min < max"},
        LoaderCase{"limit arity", "[-25.0, 25.0]", "[-25.0]", "[-25.0]\n", "[min, max]"},
        LoaderCase{"unknown section", "\n[workspace]\n", "\n[workspaces]\n[workspace]\n", "[workspaces]",
                   "unknown key 'workspaces'"},
        LoaderCase{"unknown workspace key", "z_m =", "height_m = [0.0, 1.0]\nz_m =", "height_m",
                   "unknown key 'workspace.height_m'"},
        LoaderCase{"toml syntax", "bz = 0.24", "bz = = 0.24", "bz = = 0.24", "not valid TOML"},
        LoaderCase{"missing section", "[mode]\nbranches = [\"+\", \"-\", \"+\"]\nassembly = \"plate-below\"\n",
                   "", "", "missing the [mode] section"}),
    [](const ::testing::TestParamInfo<LoaderCase>& param_info) {
      std::string name;
      for (const char* p = param_info.param.what; *p; ++p) {
        name += std::isalnum(static_cast<unsigned char>(*p)) ? *p : '_';
      }
      return name;
    });

TEST(KinGeometry, LoadOfMissingFileNamesTheFile) {
  try {
    (void)load_geometry("/nonexistent/geo.toml");
    FAIL() << "loaded a missing file";
  } catch (const GeometryError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/geo.toml: cannot open"), std::string::npos)
        << e.what();
  }
}

TEST(KinGeometry, ValidateCatchesCodeBuiltGeometries) {
  Geometry sut = reference_geometry();
  sut.nominal[*param_index("link2.L")] = 1.0;
  EXPECT_THROW(validate(sut), GeometryError);
  sut = reference_geometry();
  sut.errors[*param_index("tcp.y")] = std::nan("");
  EXPECT_THROW(validate(sut), GeometryError);
}

// Every check of validate() on a code-built geometry (the loader's cases above reach only some,
// and only through the TOML), in the order they run: the message names the value and the rule.
TEST(KinGeometry, ValidateNamesEachProblem) {
  struct Case {
    const char* what;
    void (*edit)(Geometry&);
    std::string message_start;  // the message begins so
  };
  const Case cases[] = {
      {"design not finite", [](Geometry& g) { g.nominal[*param_index("link2.L")] = std::nan(""); },
       "tau-ref-1: design link2.L is not a finite number"},
      {"error not finite",
       [](Geometry& g) {
         g.errors[*param_index("tcp.y")] = std::numeric_limits<double>::infinity();
       },
       "tau-ref-1: error of tcp.y is not a finite number"},
      {"arm axis off the column", [](Geometry& g) { g.nominal[*param_index("arm2.off")] = 0.5; },
       "tau-ref-1: design arm2.off = 0.5 must be 0: the design's arm axes lie on the column"},
      {"zero-length link", [](Geometry& g) { g.nominal[*param_index("link3.L")] = 0.0; },
       "tau-ref-1: design link3.L = 0: a link length must be > 0"},
      {"zero-length real link", [](Geometry& g) { g.errors[*param_index("link6.L")] = -2.0; },
       "tau-ref-1: design + error of link6.L = -0.958: a link length must be > 0"},
      {"arm-1 links not parallel", [](Geometry& g) { g.nominal[*param_index("link3.wz")] += 0.5; },
       "tau-ref-1: design link3: uz - wz = "},
      {"arm-1 links unequal", [](Geometry& g) { g.nominal[*param_index("link2.L")] += 0.5; },
       "tau-ref-1: design link2.L = 1.624 differs from link1.L = 1.124"},
      {"arm-2 u not vertical", [](Geometry& g) { g.nominal[*param_index("link5.uy")] += 0.5; },
       "tau-ref-1: design link5.u differs from link4.u horizontally by ("},
      {"arm-2 w not vertical", [](Geometry& g) { g.nominal[*param_index("link5.wx")] += 0.5; },
       "tau-ref-1: design link5.w differs from link4.w horizontally by ("},
      {"arm-2 unequal heights", [](Geometry& g) { g.nominal[*param_index("link5.uz")] += 0.5; },
       "tau-ref-1: design u4z - u5z = "},
      {"arm-2 links unequal", [](Geometry& g) { g.nominal[*param_index("link5.L")] += 0.5; },
       "tau-ref-1: design link5.L = 1.712 differs from link4.L = 1.212; the links of arm 2"},
      {"joint limits", [](Geometry& g) { g.limits.theta_max_rad = g.limits.theta_min_rad; },
       "tau-ref-1: joint limits must be finite with min < max"},
      {"relative limits", [](Geometry& g) { g.limits.relative_min_rad = std::nan(""); },
       "tau-ref-1: relative joint limits must be finite with min < max"},
      {"workspace radius", [](Geometry& g) { g.workspace.radius_min_m = -0.1; },
       "tau-ref-1: workspace radius must be finite with 0 <= min < max"},
      {"workspace z", [](Geometry& g) { g.workspace.z_max_m = g.workspace.z_min_m; },
       "tau-ref-1: workspace z must be finite with min < max"},
      {"workspace azimuth", [](Geometry& g) { g.workspace.azimuth_max_rad = 4.0; },
       "tau-ref-1: workspace azimuth must be finite with -180 <= min < max <= 180"},
  };
  for (const Case& c : cases) {
    Geometry sut = reference_geometry();
    c.edit(sut);
    try {
      validate(sut);
      ADD_FAILURE() << c.what << ": valid";
    } catch (const GeometryError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(c.message_start, 0), 0u) << c.what << ": " << e.what();
    }
  }
}

TEST(KinGeometry, WorkspaceAndLimits) {
  const Geometry& sut = reference_geometry();
  EXPECT_TRUE(sut.workspace.contains(Vec3(1.35, 0.0, 0.0)));
  EXPECT_TRUE(sut.workspace.contains(Workspace::to_cartesian(1.2, -2.6, 0.2)));
  EXPECT_FALSE(sut.workspace.contains(Vec3(1.1, 0.0, 0.0)));
  EXPECT_FALSE(sut.workspace.contains(Vec3(1.35, 0.0, 0.25)));
  EXPECT_FALSE(sut.workspace.contains(Workspace::to_cartesian(1.3, 2.7, 0.0)));
  EXPECT_TRUE(sut.within_limits(Vec3(0.1, 0.2, -0.1)));
  EXPECT_FALSE(sut.within_limits(Vec3(0.0, 0.5, 0.0)));           // θ2 − θ1 > 25°
  EXPECT_FALSE(sut.within_limits(Vec3(3.0, 3.0, 3.0)));           // > 170°
  EXPECT_TRUE(sut.within_limits(Vec3(2.6, 2.6 + 0.3, 2.6 - 0.3)));
}

}  // namespace
