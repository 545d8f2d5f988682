// The tau-kin CLI, run as a process: JSON values against the golden file, plain tables, and
// one clear stderr line with a non-zero exit for every kind of bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "support/kin_golden.hpp"

namespace {

struct CliRun {
  int exit_code = -1;
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

CliRun tau_kin(const std::string& args) {
  const std::string err_file = (std::filesystem::temp_directory_path() /
                                ("tau_kin_cli_err_" + std::to_string(::getpid()))).string();
  const std::string cmd = std::string(TAU_KIN_EXE) + " " + args + " 2>" + err_file;
  CliRun r;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, pipe)) > 0) r.out.append(buf, n);
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = slurp(err_file);
  std::filesystem::remove(err_file);
  return r;
}

// Numbers of the JSON array that follows "key": (flat arrays only).
std::vector<double> json_numbers(const std::string& json, const std::string& key) {
  std::vector<double> v;
  const std::size_t at = json.find("\"" + key + "\":[");
  if (at == std::string::npos) return v;
  std::size_t i = json.find('[', at) + 1;
  const std::size_t end = json.find(']', i);
  std::stringstream s(json.substr(i, end - i));
  for (std::string item; std::getline(s, item, ',');) v.push_back(std::stod(item));
  return v;
}

double json_number(const std::string& json, const std::string& key) {
  const std::size_t at = json.find("\"" + key + "\":");
  if (at == std::string::npos) return std::nan("");
  return std::stod(json.substr(at + key.size() + 3));
}

std::string str(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

void expect_one_line_error(const CliRun& r, int code, const std::string& needle) {
  EXPECT_EQ(r.exit_code, code) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(r.err.rfind("tau-kin: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
}

TEST(TauKinCli, ParamsJson) {
  const CliRun r = tau_kin("params --json --add link1.L=0.001 --add tcp.z=-2e-4");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"names\":[\"arm1.bx\",\"arm1.by\""), std::string::npos);
  EXPECT_NE(r.out.find("\"tcp.z\"]"), std::string::npos);
  const std::vector<double> nominal = json_numbers(r.out, "nominal");
  const std::vector<double> errors = json_numbers(r.out, "errors");
  ASSERT_EQ(nominal.size(), 63u);
  ASSERT_EQ(errors.size(), 63u);
  EXPECT_EQ(nominal[2], 0.55);
  EXPECT_EQ(nominal[24], 1.124);
  EXPECT_EQ(errors[24], 0.001);
  EXPECT_EQ(errors[62], -2e-4);
}

TEST(TauKinCli, IkAndFkMatchTheGoldenValues) {
  for (const auto& c : tau::kin::golden::kIk) {
    const CliRun ik = tau_kin("ik " + str(c.tcp[0]) + " " + str(c.tcp[1]) + " " + str(c.tcp[2]) + " --json");
    ASSERT_EQ(ik.exit_code, 0) << ik.err;
    const std::vector<double> theta = json_numbers(ik.out, "theta");
    ASSERT_EQ(theta.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) EXPECT_NEAR(theta[i], c.theta[i], tau::kin::golden::kTolerance);
    const CliRun fk = tau_kin("--json fk " + str(theta[0]) + " " + str(theta[1]) + " " + str(theta[2]));
    ASSERT_EQ(fk.exit_code, 0) << fk.err;
    const std::vector<double> tcp = json_numbers(fk.out, "tcp");
    ASSERT_EQ(tcp.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) EXPECT_NEAR(tcp[i], c.tcp[i], 1e-12);
  }
}

TEST(TauKinCli, FkFullMatchesTheGoldenValues) {
  for (const auto& c : tau::kin::golden::kFullFk) {
    std::string args = "fk-full " + str(c.theta[0]) + " " + str(c.theta[1]) + " " + str(c.theta[2]) + " --json";
    for (const auto& [name, delta] : c.add) args += " --add " + std::string(name) + "=" + str(delta);
    const CliRun r = tau_kin(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::vector<double> tcp = json_numbers(r.out, "tcp");
    const std::vector<double> pose = json_numbers(r.out, "pose");
    ASSERT_EQ(tcp.size(), 3u);
    ASSERT_EQ(pose.size(), 6u);
    for (std::size_t i = 0; i < 3; ++i) EXPECT_NEAR(tcp[i], c.tcp[i], tau::kin::golden::kTolerance);
    for (std::size_t i = 0; i < 6; ++i) EXPECT_NEAR(pose[i], c.pose[i], tau::kin::golden::kTolerance);
    EXPECT_GE(json_number(r.out, "iterations"), 1.0);
    EXPECT_LE(json_number(r.out, "iterations"), 6.0);
    EXPECT_LE(json_number(r.out, "residual"), 1e-13);
  }
}

TEST(TauKinCli, JacobianJsonShape) {
  const CliRun r = tau_kin("jacobian 0.1 0.05 0.12 --add link2.ux=0.001 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"names\":[\"arm1.bx\""), std::string::npos);
  const std::size_t pose_at = r.out.find("\"pose\":[[");
  const std::size_t tcp_at = r.out.find("\"tcp\":[[");
  ASSERT_NE(pose_at, std::string::npos);
  ASSERT_NE(tcp_at, std::string::npos);
  const std::string pose = r.out.substr(pose_at, tcp_at - pose_at);
  const std::string tcp = r.out.substr(tcp_at);
  EXPECT_EQ(std::count(pose.begin(), pose.end(), '['), 7);   // outer + 6 rows
  EXPECT_EQ(std::count(tcp.begin(), tcp.end(), '['), 4);     // outer + 3 rows
  EXPECT_EQ(std::count(pose.begin(), pose.end(), ','), 6 * 62 + 5 + 1);
  EXPECT_EQ(std::count(tcp.begin(), tcp.end(), ','), 3 * 62 + 2);
  // d tcp / d tcp.x is a unit-length column of the plate rotation.
  const CliRun plain = tau_kin("jacobian 0 0 0");
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_NE(plain.out.find("link6.L"), std::string::npos);
}

TEST(TauKinCli, ApproxReproducesTheGoldenDifference) {
  const CliRun r = tau_kin("approx 0 0 0 --add link1.L=0.001 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NEAR(json_number(r.out, "difference_um"), tau::kin::golden::kApproxDifferenceUm, 0.0005);
  const CliRun paper = tau_kin("approx --paper --json");
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  EXPECT_NEAR(json_number(paper.out, "difference_um"), tau::kin::golden::kApproxDifferenceUm, 0.0005);
  EXPECT_NE(paper.out.find("\"theta_deg\":[7.5,7.5,4]"), std::string::npos) << paper.out;
  const CliRun table = tau_kin("approx --paper");
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("Table 4"), std::string::npos);
  EXPECT_NE(table.out.find("j1=3.75 j2=3.75 j3=2.00"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("|TCP J - N| = 1.6963 um"), std::string::npos) << table.out;
}

TEST(TauKinCli, PlainOutputIsATable) {
  const CliRun ik = tau_kin("ik 1.35 0 0");
  ASSERT_EQ(ik.exit_code, 0) << ik.err;
  EXPECT_NE(ik.out.find("theta1"), std::string::npos);
  EXPECT_NE(ik.out.find("deg"), std::string::npos);
  const CliRun full = tau_kin("fk-full 0 0 0 --add link1.L=1e-3");
  ASSERT_EQ(full.exit_code, 0) << full.err;
  EXPECT_NE(full.out.find("1.351035755330"), std::string::npos) << full.out;
  EXPECT_NE(full.out.find("gamma"), std::string::npos);
  const CliRun params = tau_kin("params");
  ASSERT_EQ(params.exit_code, 0);
  EXPECT_NE(params.out.find("link3.wy"), std::string::npos);
}

TEST(TauKinCli, GeometryFileAndHelp) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("tau_kin_cli_geo_" + std::to_string(::getpid()) + ".toml")).string();
  {
    std::ofstream out(path);
    out << "name = \"broken\"\n[design]\nlink7.L = 1.0\n";
  }
  expect_one_line_error(tau_kin("params --geometry " + path), 1, path + ":3: unknown parameter 'link7.L'");
  std::filesystem::remove(path);
  const CliRun help = tau_kin("--help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("fk-full"), std::string::npos);
  const CliRun sub = tau_kin("approx --help");
  EXPECT_EQ(sub.exit_code, 0);
  EXPECT_NE(sub.out.find("--paper"), std::string::npos);
  EXPECT_NE(sub.out.find("--add NAME=DELTA"), std::string::npos);
}

TEST(TauKinCli, ErrorsFromTheGeometryFileAndAddAccumulate) {
  // A geometry file with [errors] link1.L = 0.0006, plus --add link1.L=0.0004: the golden 1 mm case.
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("tau_kin_cli_cal_" + std::to_string(::getpid()) + ".toml")).string();
  {
    std::ifstream in(TAU_REF_TOML_PATH);
    std::ofstream out(path);
    out << in.rdbuf() << "\n[errors]\nlink1.L = 0.0006\n";
  }
  const CliRun r = tau_kin("fk-full 0 0 0 --json --geometry " + path + " --add link1.L=0.0004");
  std::filesystem::remove(path);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<double> tcp = json_numbers(r.out, "tcp");
  ASSERT_EQ(tcp.size(), 3u);
  const auto& golden = tau::kin::golden::kFullFk[0];
  for (std::size_t i = 0; i < 3; ++i) EXPECT_NEAR(tcp[i], golden.tcp[i], 1e-11);
}

TEST(TauKinCli, BadInputGivesOneLineAndNonZeroExit) {
  expect_one_line_error(tau_kin("fk 0 0 0 --add link7.L=0.001"), 2, "unknown parameter 'link7.L'");
  expect_one_line_error(tau_kin("fk 0 nan 0"), 2, "must be a finite number");
  expect_one_line_error(tau_kin("ik 1.3 abc 0"), 2, "'abc' is not a number");
  expect_one_line_error(tau_kin("ik 1.3 0.1e 0"), 2, "is not a number");
  expect_one_line_error(tau_kin("ik 1e400 0 0"), 2, "'1e400' is out of range");
  expect_one_line_error(tau_kin("ik 1.3 0 inf"), 2, "must be a finite number");
  expect_one_line_error(tau_kin("ik 1.3 0"), 2, "ik takes 3 arguments X Y Z, got 2");
  expect_one_line_error(tau_kin("fk 0 0 0 0"), 2, "got 4");
  expect_one_line_error(tau_kin("ik 3 0 0"), 1, "unreachable");
  expect_one_line_error(tau_kin("ik -1.35 0 0"), 1, "outside the joint limits");
  expect_one_line_error(tau_kin("fk 0 2.1 -2.1"), 1, "unreachable");
  expect_one_line_error(tau_kin("wobble 1 2 3"), 2, "unknown command 'wobble'");
  expect_one_line_error(tau_kin(""), 2, "missing command");
  expect_one_line_error(tau_kin("ik 1 2 3 --frobnicate"), 2, "unknown option '--frobnicate'");
  expect_one_line_error(tau_kin("fk 0 0 0 --paper"), 2, "--paper");
  expect_one_line_error(tau_kin("fk 0 0 0 --add link1.L"), 2, "expected NAME=DELTA");
  expect_one_line_error(tau_kin("fk 0 0 0 --geometry"), 2, "--geometry: missing value FILE");
  expect_one_line_error(tau_kin("fk 0 0 0 --add link6.L=-2"), 1, "link length must be > 0");
  expect_one_line_error(tau_kin("params --geometry /nonexistent.toml"), 1, "/nonexistent.toml: cannot open");
}

// --batch: the same numbers as one point at a time, in order, and a bad line named by file:line.
TEST(TauKinCli, BatchGivesTheSameValuesAsSinglePointsAndNamesABadLine) {
  const std::string in = (std::filesystem::temp_directory_path() /
                          ("tau_kin_batch_" + std::to_string(::getpid()) + ".csv")).string();
  {
    std::ofstream f(in);
    f << "theta1,theta2,theta3\n0.1,0.05,0.12\n\n# a comment\n-0.2 0.1 0.3\n";
  }
  const CliRun batch = tau_kin("fk-full --batch " + in + " --add link1.L=0.001");
  ASSERT_EQ(batch.exit_code, 0) << batch.err;
  std::istringstream rows(batch.out);
  std::string header, row1, row2, extra;
  std::getline(rows, header);
  std::getline(rows, row1);
  std::getline(rows, row2);
  EXPECT_EQ(header, "x,y,z");
  EXPECT_FALSE(std::getline(rows, extra)) << extra;
  const std::string points[2][3] = {{"0.1", "0.05", "0.12"}, {"-0.2", "0.1", "0.3"}};
  const std::string* got[2] = {&row1, &row2};
  for (int k = 0; k < 2; ++k) {
    const CliRun one = tau_kin("fk-full " + points[k][0] + " " + points[k][1] + " " + points[k][2] +
                               " --add link1.L=0.001 --json");
    ASSERT_EQ(one.exit_code, 0) << one.err;
    const std::vector<double> tcp = json_numbers(one.out, "tcp");
    ASSERT_EQ(tcp.size(), 3u);
    std::stringstream s(*got[k]);
    for (std::size_t i = 0; i < 3; ++i) {
      std::string item;
      std::getline(s, item, ',');
      EXPECT_EQ(std::stod(item), tcp[i]) << "row " << k + 1;
    }
  }
  const CliRun ik = tau_kin("ik --batch " + in);  // these are joints, not TCPs: unreachable
  expect_one_line_error(ik, 1, in + ":2: ");
  {
    std::ofstream f(in);
    f << "0.1,0.05,0.12\n0.1,zz,0.1\n";
  }
  expect_one_line_error(tau_kin("fk --batch " + in), 1, in + ":2: 'zz' is not a number");
  expect_one_line_error(tau_kin("fk --batch " + in + " 1 2 3"), 2, "--batch takes no point arguments");
  expect_one_line_error(tau_kin("fk --batch /nonexistent.csv"), 1, "cannot open '/nonexistent.csv'");
  expect_one_line_error(tau_kin("params --batch " + in), 2, "--batch");
  std::filesystem::remove(in);
}

}  // namespace

// ---- ik --table: the compensated inverse (issue 4) -------------------------------------------
#include "tau/comp/compensation.hpp"
#include "tau/kin/full_model.hpp"

namespace {

TEST(TauKinCli, IkWithTableIsTheCompensatedInverseOfTheRealRobot) {
  tau::kin::Geometry real = tau::kin::reference_geometry();
  real.add_error("link1.L", 0.001);
  real.add_error("arm2.off", 0.0005);
  // A table over a small box around the target keeps the test fast; the whole-workspace
  // table is tested in tests/comp.
  tau::comp::GridSpec spec;
  spec.r_min_m = 1.28;
  spec.r_max_m = 1.34;
  spec.phi_min_rad = 0.0;
  spec.phi_max_rad = 0.15;
  spec.z_min_m = 0.0;
  spec.z_max_m = 0.1;
  spec.spacing_m = 0.02;
  const tau::comp::Table table = tau::comp::Table::build(
      spec, tau::kin::geometry_hash(real),
      [&](const Eigen::Vector3d& x) { return tau::comp::exact_correction(real, x); });
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("tau_kin_cli_table_" + std::to_string(::getpid()))).string();
  table.save(path);

  const std::string adds = " --add link1.L=0.001 --add arm2.off=0.0005";
  const CliRun r = tau_kin("ik 1.3 0.1 0.05 --json --table " + path + adds);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<double> theta = json_numbers(r.out, "theta");
  ASSERT_EQ(theta.size(), 3U) << r.out;
  const auto fk = tau::kin::full_fk(real, tau::kin::Vec3(theta[0], theta[1], theta[2]));
  ASSERT_EQ(fk.status, tau::kin::Status::kOk);
  EXPECT_LT((fk.tcp_m - tau::kin::Vec3(1.3, 0.1, 0.05)).norm(), 0.05e-6);
  // The nominal inverse of the same target misses the real robot's TCP by far more.
  const CliRun nominal = tau_kin("ik 1.3 0.1 0.05 --json" + adds);
  const std::vector<double> t0 = json_numbers(nominal.out, "theta");
  ASSERT_EQ(t0.size(), 3U);
  const auto fk0 = tau::kin::full_fk(real, tau::kin::Vec3(t0[0], t0[1], t0[2]));
  EXPECT_GT((fk0.tcp_m - tau::kin::Vec3(1.3, 0.1, 0.05)).norm(), 100e-6);

  // A table for another geometry, a point outside the table, a missing file: clear refusals.
  CliRun bad = tau_kin("ik 1.3 0.1 0.05 --table " + path);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("rebuild the table"), std::string::npos) << bad.err;
  bad = tau_kin("ik 1.45 0.1 0.05 --table " + path + adds);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("outside the compensation table"), std::string::npos) << bad.err;
  bad = tau_kin("ik 1.3 0.1 0.05 --table /nonexistent/t.tab");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("/nonexistent/t.tab"), std::string::npos) << bad.err;
  bad = tau_kin("fk 0 0 0 --table " + path);
  EXPECT_EQ(bad.exit_code, 2);
  std::filesystem::remove(path);
}

}  // namespace
