// Tests of the model-independent calibration pieces: measurement CSV, SVD elimination, error
// budget, Levenberg–Marquardt.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <string>

#include "tau/calib/identifiability.hpp"
#include "tau/calib/levenberg_marquardt.hpp"
#include "tau/calib/measurements.hpp"

namespace {

namespace calib = tau::calib;
using tau::calib::CsvError;
using tau::calib::parse_measurements_csv;

std::string csv_error(const std::string& text, int* line = nullptr) {
  std::istringstream in(text);
  try {
    (void)parse_measurements_csv(in, "m.csv");
  } catch (const CsvError& e) {
    if (line) *line = e.line();
    return e.what();
  }
  return "";
}

TEST(MeasurementsCsv, ParsesRowsCommentsAndBlankLines) {
  std::istringstream in(
      "# tracker run 3\ntheta1,theta2,theta3,x,y,z\n0.1,0.2,0.3,1.25,-0.5,0.02\n\n"
      " -1e-3 , 2 ,+3,4,5,6\r\n");
  const auto rows = parse_measurements_csv(in, "m.csv");
  ASSERT_EQ(rows.size(), 2U);
  EXPECT_EQ(rows[0].theta_rad, Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_EQ(rows[0].tcp_m, Eigen::Vector3d(1.25, -0.5, 0.02));
  EXPECT_EQ(rows[1].theta_rad, Eigen::Vector3d(-1e-3, 2, 3));
  EXPECT_EQ(rows[1].tcp_m, Eigen::Vector3d(4, 5, 6));
}

TEST(MeasurementsCsv, FieldsAndNumbers) {
  const std::vector<std::string_view> f = calib::csv_fields(" 1 ,\t2,,3\r");
  ASSERT_EQ(f.size(), 4U);
  EXPECT_EQ(f[0], "1");
  EXPECT_EQ(f[1], "2");
  EXPECT_EQ(f[2], "");
  EXPECT_EQ(f[3], "3");
  EXPECT_EQ(calib::csv_fields("").size(), 1U);
  EXPECT_EQ(calib::parse_csv_number(" +2.5e-3 ").value, 2.5e-3);
  EXPECT_EQ(calib::parse_csv_number("-7").value, -7.0);
  EXPECT_EQ(calib::parse_csv_number("-7").problem, "");
  EXPECT_EQ(calib::parse_csv_number("").problem, " is empty");
  EXPECT_EQ(calib::parse_csv_number("1,5").problem, ": '1,5' is not a number");
  EXPECT_EQ(calib::parse_csv_number("0x10").problem, ": '0x10' is not a number");
  EXPECT_EQ(calib::parse_csv_number("++1").problem, ": '++1' is not a number");
  EXPECT_EQ(calib::parse_csv_number("-inf").problem, ": value is not finite");
  EXPECT_EQ(calib::parse_csv_number("1e999").problem, ": '1e999' is out of range");
}

TEST(MeasurementsCsv, ErrorsNameTheLineAndTheProblem) {
  int line = 0;
  EXPECT_EQ(csv_error("theta1,theta2,theta3,x,y,z\n1,2,3,4,5,6\n1,2,3,4,5\n", &line),
            "m.csv:3: expected 6 columns (theta1,theta2,theta3,x,y,z), got 5");
  EXPECT_EQ(line, 3);
  EXPECT_EQ(csv_error("theta1,theta2,theta3,x,y,z\n\n1,2,3,4,abc,6\n", &line),
            "m.csv:3: column y: 'abc' is not a number");
  EXPECT_EQ(csv_error("theta1,theta2,theta3,x,y,z\n1,2,3,4,5,6,7\n", &line),
            "m.csv:2: too many columns: expected 6 (theta1,theta2,theta3,x,y,z)");
  EXPECT_EQ(csv_error("theta1,theta2,theta3,x,y,z\n1,,3,4,5,6\n"),
            "m.csv:2: column theta2 is empty");
  EXPECT_EQ(csv_error("theta1,theta2,theta3,x,y,z\n1,2,3,inf,5,6\n"),
            "m.csv:2: column x: value is not finite");
  EXPECT_EQ(csv_error("theta1,theta2,theta3,x,y,z\n1,2,3,4,5,6e\n"),
            "m.csv:2: column z: '6e' is not a number");
  EXPECT_EQ(csv_error("x,y,z,theta1,theta2,theta3\n1,2,3,4,5,6\n"),
            "m.csv:1: expected the header 'theta1,theta2,theta3,x,y,z', got "
            "'x,y,z,theta1,theta2,theta3'");
  EXPECT_EQ(csv_error("theta1,theta2,theta3,x,y,z\n"),
            "m.csv:1: no measurement rows after the header");
  EXPECT_EQ(csv_error(""), "m.csv:0: empty file: expected the header 'theta1,theta2,theta3,x,y,z'");
}

TEST(MeasurementsCsv, MissingFileIsAClearError) {
  try {
    (void)tau::calib::read_measurements_csv("/nonexistent/m.csv");
    FAIL() << "no error";
  } catch (const CsvError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/m.csv:0: cannot open the measurement file");
  }
}

TEST(MeasurementsCsv, WriteThenReadRoundTripsExactly) {
  std::vector<tau::calib::Measurement> rows(3);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  for (auto& m : rows) {
    m.theta_rad = Eigen::Vector3d(n(rng), n(rng), n(rng));
    m.tcp_m = Eigen::Vector3d(n(rng), n(rng), n(rng));
  }
  std::stringstream io;
  tau::calib::write_measurements_csv(io, rows);
  const auto back = parse_measurements_csv(io, "rt.csv");
  ASSERT_EQ(back.size(), rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(back[i].theta_rad, rows[i].theta_rad);
    EXPECT_EQ(back[i].tcp_m, rows[i].tcp_m);
  }
}

TEST(Identifiability, FindsPlantedDependenciesAndRemovesOnePerDirection) {
  // 8 columns; col 5 = col 1 − 2·col 2 and col 7 = 3·col 0: rank 6, two redundant.
  std::mt19937_64 rng(6);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd J(30, 8);
  for (Eigen::Index i = 0; i < J.rows(); ++i)
    for (Eigen::Index j = 0; j < J.cols(); ++j) J(i, j) = n(rng);
  J.col(5) = J.col(1) - 2.0 * J.col(2);
  J.col(7) = 3.0 * J.col(0);
  const auto sut = tau::calib::analyze_identifiability(J);
  EXPECT_EQ(sut.rank, 6);
  ASSERT_EQ(sut.redundant.size(), 2U);
  ASSERT_EQ(sut.identifiable.size(), 6U);
  EXPECT_LT(sut.condition, 1e3);
  EXPECT_LT(sut.singular_values(6), 1e-12 * sut.singular_values(0));
  // One of {0, 7} and one of {1, 2, 5} go (which one depends on how the SVD mixes the two null
  // directions), exactly one per direction.
  const auto has = [&](int c) {
    return std::find(sut.redundant.begin(), sut.redundant.end(), c) != sut.redundant.end();
  };
  EXPECT_EQ(int(has(0)) + int(has(7)), 1);
  EXPECT_EQ(int(has(1)) + int(has(2)) + int(has(5)), 1);
  EXPECT_LT(tau::calib::condition_number(J, sut.identifiable), 1e3);
  EXPECT_GT(tau::calib::condition_number(J, {0, 7}), 1e12);
}

TEST(Identifiability, KeptColumnsAreNeverRemoved) {
  // col 4 = col 0 + col 1 + col 2 + col 3 (col 4 dominates the null vector); keeping col 4 —
  // like a tracker frame that must be estimated — removes one of cols 0..3 instead.
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd J(30, 6);
  for (Eigen::Index i = 0; i < J.rows(); ++i)
    for (Eigen::Index j = 0; j < J.cols(); ++j) J(i, j) = n(rng);
  J.col(4) = 4.0 * (J.col(0) + J.col(1) + J.col(2) + J.col(3));
  const auto free = tau::calib::analyze_identifiability(J);
  ASSERT_EQ(free.redundant.size(), 1U);
  tau::calib::IdentifiabilityOptions opt;
  opt.keep = {free.redundant.front()};
  const auto sut = tau::calib::analyze_identifiability(J, opt);
  ASSERT_EQ(sut.redundant.size(), 1U);
  EXPECT_NE(sut.redundant.front(), free.redundant.front());
  EXPECT_NE(std::find(sut.identifiable.begin(), sut.identifiable.end(), free.redundant.front()),
            sut.identifiable.end());
  EXPECT_LT(sut.condition, 1e3);
}

TEST(Identifiability, RemovesPoorlyObservableColumnsUntilWellConditioned) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd J(40, 5);
  for (Eigen::Index i = 0; i < J.rows(); ++i)
    for (Eigen::Index j = 0; j < J.cols(); ++j) J(i, j) = n(rng);
  J.col(3) *= 1e-6;  // observable in exact arithmetic, useless in practice
  tau::calib::IdentifiabilityOptions opt;
  opt.condition_limit = 1e4;
  const auto sut = tau::calib::analyze_identifiability(J, opt);
  EXPECT_EQ(sut.rank, 5);
  ASSERT_EQ(sut.redundant, std::vector<int>{3});
  EXPECT_LT(sut.condition, 10.0);
}

TEST(ErrorBudget, ToleranceKeepsTheWorstPoseWithinTheAccuracy) {
  Eigen::MatrixXd J(6, 2);  // two poses
  J << 1.0, 0.0,            //
      0.0, 2.0,             //
      0.0, 0.0,             //
      3.0, 0.0,             //
      4.0, 0.5,             //
      0.0, 0.0;
  const auto sut = tau::calib::error_budget(J, {0, 1}, 10e-6);
  ASSERT_EQ(sut.size(), 2U);
  EXPECT_DOUBLE_EQ(sut[0].worst_sensitivity, 5.0);
  EXPECT_DOUBLE_EQ(sut[0].alone, 2e-6);
  EXPECT_DOUBLE_EQ(sut[1].alone, 5e-6);  // pose 1: |(0, 2, 0)| = 2
  EXPECT_DOUBLE_EQ(sut[1].shared, sut[1].alone / std::sqrt(2.0));
  EXPECT_THROW((void)tau::calib::error_budget(J, {0}, -1.0), std::invalid_argument);
  EXPECT_THROW((void)tau::calib::error_budget(J, {2}, 1e-6), std::invalid_argument);
}

TEST(LevenbergMarquardt, FitsANonlinearModelAndItsUncertainty) {
  // y = a·exp(b·t) + c with noise σ = 0.01; 200 samples.
  const Eigen::Vector3d truth(2.0, -1.3, 0.5);
  std::mt19937_64 rng(8);
  std::normal_distribution<double> noise(0.0, 0.01);
  Eigen::VectorXd t(200), y(200);
  for (int i = 0; i < 200; ++i) {
    t(i) = 0.02 * i;
    y(i) = truth(0) * std::exp(truth(1) * t(i)) + truth(2) + noise(rng);
  }
  const auto f = [&](const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) {
    r.resize(200);
    if (J) J->resize(200, 3);
    for (int i = 0; i < 200; ++i) {
      const double e = std::exp(x(1) * t(i));
      r(i) = x(0) * e + x(2) - y(i);
      if (J) {
        (*J)(i, 0) = e;
        (*J)(i, 1) = x(0) * t(i) * e;
        (*J)(i, 2) = 1.0;
      }
    }
    return true;
  };
  const auto sut = tau::calib::levenberg_marquardt(f, Eigen::Vector3d(1.0, 0.0, 0.0));
  EXPECT_TRUE(sut.converged);
  EXPECT_NEAR(sut.rms, 0.01, 0.0015);
  EXPECT_GT(sut.initial_rms, 10 * sut.rms);
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(sut.stddev(i), 0.0);
    EXPECT_LT(std::abs(sut.x(i) - truth(i)), 4.0 * sut.stddev(i)) << i;
  }
}

TEST(LevenbergMarquardt, RefusesUnderdeterminedProblems) {
  const auto f = [](const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd* J) {
    r = x;
    if (J) *J = Eigen::MatrixXd::Identity(x.size(), x.size());
    return true;
  };
  EXPECT_THROW((void)tau::calib::levenberg_marquardt(f, Eigen::Vector3d(1, 2, 3)),
               std::runtime_error);
}

}  // namespace
