#pragma once
// Laser-tracker measurements: joint angles and the measured TCP position, as CSV with the header
// `theta1,theta2,theta3,x,y,z` (rad, m; world frame).
#include <Eigen/Core>
#include <cstddef>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace tau::calib {

struct Measurement {
  Eigen::Vector3d theta_rad = Eigen::Vector3d::Zero();  ///< drive angles [rad]
  Eigen::Vector3d tcp_m = Eigen::Vector3d::Zero();      ///< measured TCP, world frame [m]
  int line = 0;  ///< line in the source file (0 when not read from a file)
};

/// A malformed measurement file; what() reads `FILE:LINE: problem`.
class CsvError : public std::runtime_error {
 public:
  CsvError(const std::string& source, int line, const std::string& problem);
  [[nodiscard]] int line() const noexcept { return line_; }

 private:
  int line_;
};

/// Checks a CSV file's header line (blanks ignored) against `expected`, e.g.
/// "theta1,theta2,theta3"; throws CsvError naming what it got.
void check_csv_header(const std::string& source, int line, std::string_view text,
                      std::string_view expected);

/// The fields of one CSV line, split at every comma, blanks (and a CR) around each removed.
std::vector<std::string_view> csv_fields(std::string_view line);

/// One CSV field read as a number (locale-independent, a leading '+' allowed, nothing after it).
struct CsvNumber {
  double value = 0.0;
  /// Empty when the field is a finite number, else what is wrong, written to follow the field's
  /// name: " is empty", ": 'abc' is not a number", ": '1e999' is out of range",
  /// ": value is not finite".
  std::string problem;
};
CsvNumber parse_csv_number(std::string_view field);

/// A measurement the model cannot use (e.g. joint angles the design cannot reach). It carries
/// where the measurement came from, so a tool can name it as `FILE:LINE: problem` without
/// taking the text apart; what() reads `line N: problem` (or `measurement K: problem` when the
/// measurement was not read from a file).
class MeasurementError : public std::runtime_error {
 public:
  MeasurementError(const Measurement& measurement, std::size_t index, const std::string& problem);
  /// Line in the source file; 0 when not read from a file.
  [[nodiscard]] int line() const noexcept { return line_; }
  /// Position in the measurement list, 0-based.
  [[nodiscard]] std::size_t index() const noexcept { return index_; }
  /// What is wrong, without the location.
  [[nodiscard]] const std::string& problem() const noexcept { return problem_; }

 private:
  int line_;
  std::size_t index_;
  std::string problem_;
};

/// Parses CSV from a stream; `source` names it in errors. Empty lines and lines starting with
/// '#' are skipped. Throws CsvError (bad header, wrong column count, non-numeric or non-finite
/// value, no data rows).
std::vector<Measurement> parse_measurements_csv(std::istream& in, const std::string& source);
/// Reads a CSV file; throws CsvError (also when the file cannot be opened).
std::vector<Measurement> read_measurements_csv(const std::string& path);
/// Writes a CSV file with full double precision. Throws std::runtime_error on I/O error.
void write_measurements_csv(const std::string& path, const std::vector<Measurement>& rows);
void write_measurements_csv(std::ostream& out, const std::vector<Measurement>& rows);

}  // namespace tau::calib
