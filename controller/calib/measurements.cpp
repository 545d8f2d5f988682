#include "tau/calib/measurements.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <istream>
#include <ostream>
#include <string_view>

namespace tau::calib {

namespace {

constexpr const char* kHeader = "theta1,theta2,theta3,x,y,z";
constexpr const char* kColumns[6] = {"theta1", "theta2", "theta3", "x", "y", "z"};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

}  // namespace

CsvError::CsvError(const std::string& source, int line, const std::string& problem)
    : std::runtime_error(source + ":" + std::to_string(line) + ": " + problem), line_(line) {}

std::vector<std::string_view> csv_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(
        trim(line.substr(start, comma == std::string_view::npos ? line.npos : comma - start)));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

CsvNumber parse_csv_number(std::string_view field) {
  CsvNumber n;
  field = trim(field);
  if (field.empty()) {
    n.problem = " is empty";
    return n;
  }
  const char* b = field.data();
  const char* e = field.data() + field.size();
  if (*b == '+') ++b;
  const auto [ptr, ec] = std::from_chars(b, e, n.value);
  if (ec == std::errc::result_out_of_range && ptr == e) {
    n.problem = ": '" + std::string(field) + "' is out of range";
  } else if (ec != std::errc() || ptr != e) {
    n.problem = ": '" + std::string(field) + "' is not a number";
  } else if (!std::isfinite(n.value)) {
    n.problem = ": value is not finite";
  }
  return n;
}

namespace {

std::string location(const Measurement& m, std::size_t index) {
  if (m.line > 0) return "line " + std::to_string(m.line);
  return "measurement " + std::to_string(index + 1);
}

}  // namespace

void check_csv_header(const std::string& source, int line, std::string_view text,
                      std::string_view expected) {
  std::string compact;
  for (char c : text) {
    if (c != ' ' && c != '\t') compact += c;
  }
  if (compact != expected) {
    throw CsvError(
        source, line,
        "expected the header '" + std::string(expected) + "', got '" + std::string(text) + "'");
  }
}

MeasurementError::MeasurementError(const Measurement& measurement, std::size_t index,
                                   const std::string& problem)
    : std::runtime_error(location(measurement, index) + ": " + problem),
      line_(measurement.line),
      index_(index),
      problem_(problem) {}

std::vector<Measurement> parse_measurements_csv(std::istream& in, const std::string& source) {
  std::vector<Measurement> rows;
  std::string text;
  int line_no = 0;
  bool header_seen = false;
  while (std::getline(in, text)) {
    ++line_no;
    const std::string_view line = trim(text);
    if (line.empty() || line.front() == '#') continue;
    if (!header_seen) {
      check_csv_header(source, line_no, line, kHeader);
      header_seen = true;
      continue;
    }
    Measurement m;
    m.line = line_no;
    const std::vector<std::string_view> fields = csv_fields(line);
    if (fields.size() > 6) {
      throw CsvError(source, line_no,
                     "too many columns: expected 6 (" + std::string(kHeader) + ")");
    }
    int column = 0;
    for (const std::string_view field : fields) {
      const CsvNumber n = parse_csv_number(field);
      if (!n.problem.empty()) {
        throw CsvError(source, line_no, std::string("column ") + kColumns[column] + n.problem);
      }
      (column < 3 ? m.theta_rad : m.tcp_m)(column % 3) = n.value;
      ++column;
    }
    if (column != 6) {
      throw CsvError(
          source, line_no,
          "expected 6 columns (" + std::string(kHeader) + "), got " + std::to_string(column));
    }
    rows.push_back(m);
  }
  if (!header_seen) {
    throw CsvError(source, line_no,
                   "empty file: expected the header '" + std::string(kHeader) + "'");
  }
  if (rows.empty()) throw CsvError(source, line_no, "no measurement rows after the header");
  return rows;
}

std::vector<Measurement> read_measurements_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CsvError(path, 0, "cannot open the measurement file");
  return parse_measurements_csv(in, path);
}

void write_measurements_csv(std::ostream& out, const std::vector<Measurement>& rows) {
  out << kHeader << '\n' << std::setprecision(17);
  for (const Measurement& m : rows) {
    out << m.theta_rad(0) << ',' << m.theta_rad(1) << ',' << m.theta_rad(2) << ',' << m.tcp_m(0)
        << ',' << m.tcp_m(1) << ',' << m.tcp_m(2) << '\n';
  }
}

void write_measurements_csv(const std::string& path, const std::vector<Measurement>& rows) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  write_measurements_csv(out, rows);
  out.close();
  if (!out) throw std::runtime_error(path + ": write failed");
}

}  // namespace tau::calib
