#include "tau-cell/csv.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string_view>

#include "tau/cli/args.hpp"

namespace tau::cell {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

std::vector<std::string_view> fields_of(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t pos = 0;
  for (;;) {
    const std::size_t comma = line.find(',', pos);
    out.push_back(trim(line.substr(pos, comma == std::string_view::npos ? comma : comma - pos)));
    if (comma == std::string_view::npos) return out;
    pos = comma + 1;
  }
}

std::string number_text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

}  // namespace

std::vector<StreamPoint> parse_stream_csv(std::istream& in, const std::string& name) {
  auto fail = [&name](int line, const std::string& what) -> StreamFileError {
    return {name + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " + what, line};
  };
  std::vector<StreamPoint> points;
  bool header = false;
  std::string raw;
  int line = 0;
  while (std::getline(in, raw)) {
    ++line;
    std::string_view text = raw;
    if (const std::size_t hash = text.find('#'); hash != std::string_view::npos) {
      text = text.substr(0, hash);
    }
    text = trim(text);
    if (text.empty()) continue;
    const std::vector<std::string_view> f = fields_of(text);
    if (!header) {
      if (f.size() != 4 || f[0] != "t" || f[1] != "x" || f[2] != "y" || f[3] != "z") {
        throw fail(line, "expected the header line t,x,y,z, got '" + std::string(text) + "'");
      }
      header = true;
      continue;
    }
    if (f.size() != 4) {
      throw fail(line, "expected 4 values t,x,y,z, got " + std::to_string(f.size()));
    }
    StreamPoint pt;
    pt.line = line;
    try {
      pt.t_s = tau::cli::parse_number("t", f[0]);
      pt.p[0] = tau::cli::parse_number("x", f[1]);
      pt.p[1] = tau::cli::parse_number("y", f[2]);
      pt.p[2] = tau::cli::parse_number("z", f[3]);
    } catch (const tau::cli::UsageError& e) {
      throw fail(line, e.what());
    }
    if (!points.empty() && !(pt.t_s > points.back().t_s)) {
      throw fail(line, "t " + number_text(pt.t_s) + " is not after the previous point's t " +
                           number_text(points.back().t_s) + " (line " +
                           std::to_string(points.back().line) + "): times must strictly increase");
    }
    points.push_back(pt);
  }
  if (in.bad()) throw fail(0, "read error");
  if (!header) throw fail(0, "empty: expected the header line t,x,y,z and points");
  if (points.empty()) throw fail(0, "no points after the header");
  return points;
}

std::vector<StreamPoint> read_stream_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw StreamFileError(path + ": cannot open: " + std::strerror(errno), 0);
  return parse_stream_csv(in, path);
}

void shift_to_start(std::vector<StreamPoint>& points, const double (&start)[3]) noexcept {
  if (points.empty()) return;
  double offset[3];
  for (int i = 0; i < 3; ++i) offset[i] = start[i] - points.front().p[i];
  for (StreamPoint& pt : points) {
    for (int i = 0; i < 3; ++i) pt.p[i] += offset[i];
  }
}

double stream_duration_s(const std::vector<StreamPoint>& points) noexcept {
  return points.empty() ? 0.0 : points.back().t_s - points.front().t_s;
}

StreamGap stream_max_gap(const std::vector<StreamPoint>& points) noexcept {
  StreamGap g;
  for (std::size_t i = 1; i < points.size(); ++i) {
    const double gap = points[i].t_s - points[i - 1].t_s;
    if (gap > g.gap_s) g = {gap, i};
  }
  return g;
}

}  // namespace tau::cell
