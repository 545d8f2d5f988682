// Fuzz target: the laser-tracker measurement CSV loader (tau::calib::parse_measurements_csv).
// Any text gives either CsvError "SOURCE:LINE: problem" or rows; then the rows are every data
// line of the text (no line silently dropped or merged: as many rows as non-empty,
// non-comment lines after the header, each with its own line number), every value is finite,
// and writing them and reading them back gives the same values bit for bit.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_input.hpp"
#include "loader_check.hpp"
#include "tau/calib/measurements.hpp"

namespace {

constexpr std::string_view kSource = "fuzz.csv";

/// Lines after the header that hold data: split at '\n', blanks and tabs trimmed (and a
/// trailing '\r'), empty and '#' lines skipped. Returns their 1-based line numbers.
std::vector<int> data_lines(std::string_view text) {
  std::vector<int> lines;
  int line = 0;
  bool header = false;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view l = text.substr(start, end - start);
    start = end + 1;
    ++line;
    while (!l.empty() && (l.front() == ' ' || l.front() == '\t')) l.remove_prefix(1);
    while (!l.empty() && (l.back() == ' ' || l.back() == '\t' || l.back() == '\r')) {
      l.remove_suffix(1);
    }
    if (l.empty() || l.front() == '#') continue;
    if (!header) {
      header = true;
      continue;
    }
    lines.push_back(line);
  }
  return lines;
}

}  // namespace

// NOLINTNEXTLINE(readability-identifier-naming): the name libFuzzer calls
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<tau::calib::Measurement> rows;
  try {
    std::istringstream in(text);
    rows = tau::calib::parse_measurements_csv(in, std::string(kSource));
  } catch (const tau::calib::CsvError& e) {
    TAU_FUZZ_CHECK(tau::fuzz::names_source(e.what(), kSource, true),
                   "CsvError reads SOURCE:LINE: problem");
    return 0;
  }
  const std::vector<int> lines = data_lines(text);
  TAU_FUZZ_CHECK(rows.size() == lines.size(), "one row per data line: none dropped or merged");
  for (std::size_t i = 0; i < rows.size(); ++i) {
    TAU_FUZZ_CHECK(rows[i].line == lines[i], "each row carries its own line number");
    TAU_FUZZ_CHECK(rows[i].theta_rad.allFinite() && rows[i].tcp_m.allFinite(), "values are finite");
  }
  std::ostringstream out;
  tau::calib::write_measurements_csv(out, rows);
  std::istringstream back(out.str());
  const std::vector<tau::calib::Measurement> again =
      tau::calib::parse_measurements_csv(back, "round trip");
  TAU_FUZZ_CHECK(again.size() == rows.size(), "round trip keeps the rows");
  for (std::size_t i = 0; i < rows.size(); ++i) {
    TAU_FUZZ_CHECK(again[i].theta_rad == rows[i].theta_rad && again[i].tcp_m == rows[i].tcp_m,
                   "round trip keeps the values exactly");
  }
  return 0;
}
