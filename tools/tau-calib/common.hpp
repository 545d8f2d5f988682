#pragma once
// Shared by the tau-calib commands: the parsed command line, the geometry it names, number and
// JSON formatting, and writing files so that a failure leaves nothing behind.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <map>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <unistd.h>
#include <vector>

#include "tau/calib/calibration.hpp"
#include "tau/cli/args.hpp"
#include "tau/kin/kinematics.hpp"

namespace tau::calib_tool {

constexpr double kArcsecPerRad = 180.0 / std::numbers::pi * 3600.0;

using UsageError = cli::UsageError;

// ---- command line -------------------------------------------------------------------------------

struct Args {
  std::string command;
  std::map<std::string, std::string> values;  // option -> value, checked by each command
  std::vector<std::string> adds;
  bool json = false;

  [[nodiscard]] bool has(const std::string& k) const { return values.count(k) != 0; }
  [[nodiscard]] std::string str(const std::string& k, const std::string& def = "") const {
    const auto it = values.find(k);
    return it == values.end() ? def : it->second;
  }
  [[nodiscard]] std::string required(const std::string& k) const {
    if (!has(k)) throw UsageError(command + ": " + k + " is required");
    return values.at(k);
  }
};

inline double parse_double(const std::string& opt, const std::string& text) {
  return cli::parse_number(opt, text);
}

inline long parse_int(const std::string& opt, const std::string& text, long min, long max) {
  return static_cast<long>(cli::parse_integer(opt, text, min, max));
}

inline double positive(const std::string& opt, double v) {
  if (!(v > 0.0)) throw UsageError(opt + ": must be > 0");
  return v;
}

inline kin::Geometry load_geometry(const Args& a) {
  kin::Geometry g = kin::load_geometry_or_reference(a.str("--geometry"));
  for (const std::string& add : a.adds) {
    const auto eq = add.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw UsageError("--add: expected NAME=DELTA, got '" + add + "'");
    }
    const std::string name = add.substr(0, eq);
    if (!kin::param_index(name)) {
      throw UsageError("--add: unknown parameter '" + name + "' (names like arm1.off, link3.L, tcp.z)");
    }
    g.add_error(name, parse_double("--add " + name, add.substr(eq + 1)));
  }
  if (a.has("--random-errors")) {
    const double sigma = parse_double("--random-errors", a.str("--random-errors"));
    if (!(sigma >= 0.0)) throw UsageError("--random-errors: must be >= 0");
    const auto seed = static_cast<std::uint64_t>(
        parse_int("--error-seed", a.str("--error-seed", "1"), 0, 1L << 62));
    kin::Geometry r = g;
    calib::randomize_errors(r, sigma, sigma, seed);
    g.errors += r.errors;
  } else if (a.has("--error-seed")) {
    throw UsageError("--error-seed: only meaningful with --random-errors");
  }
  return g;
}

// ---- output helpers -----------------------------------------------------------------------------

inline std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

inline std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s << std::setprecision(12) << v;
  return s.str();
}

template <typename Range, typename F>
inline std::string json_array(const Range& r, F f) {
  std::string out = "[";
  bool first = true;
  for (const auto& x : r) {
    if (!first) out += ",";
    first = false;
    out += f(x);
  }
  return out + "]";
}

inline std::string fmt(double v, int sig = 3) {
  std::ostringstream s;
  s << std::setprecision(sig) << v;
  return s.str();
}

/// A parameter value in the paper's units: µm/mm for lengths, arcsec for angles.
inline std::string fmt_param(int index, double v) {
  if (!std::isfinite(v)) return "unbounded";
  if (kin::param_is_angle(index)) return fmt(v * kArcsecPerRad) + " arcsec";
  if (std::abs(v) >= 1e-3) return fmt(v * 1e3) + " mm";
  return fmt(v * 1e6) + " um";
}

inline std::string unit_of(int index) { return kin::param_is_angle(index) ? "rad" : "m"; }

inline std::string names_json(const std::vector<int>& idx) {
  return json_array(idx, [](int i) { return json_string(kin::param_name(i)); });
}

inline std::string names_text(const std::vector<int>& idx) {
  std::string out;
  for (int i : idx) {
    if (!out.empty()) out += ' ';
    out.append(kin::param_name(i));
  }
  return out;
}

inline std::string hash_text(std::uint64_t h) {
  std::ostringstream s;
  s << "0x" << std::hex << std::setw(16) << std::setfill('0') << h;
  return s.str();
}

// ---- files --------------------------------------------------------------------------------------

/// Writes through `write(tmp)` to a temporary file beside `path`, then renames it into place:
/// a failure leaves no partial file (and an older file untouched).
template <typename F>
void write_atomically(const std::string& path, F write) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  try {
    write(tmp);
    std::filesystem::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

/// Runs f on the measurements read from `file`: a MeasurementError becomes `file:line: problem`,
/// any other refusal (too few poses, badly spread, a tracker too far) `file: problem`.
template <typename F>
auto naming_file(const std::string& file, F f) {
  try {
    return f();
  } catch (const calib::MeasurementError& e) {
    if (e.line() > 0) throw std::runtime_error(file + ":" + std::to_string(e.line()) + ": " + e.problem());
    throw std::runtime_error(file + ": " + e.what());
  } catch (const calib::CsvError&) {
    throw;
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(file + ": " + e.what());
  }
}

inline calib::MeasurementFrame frame_of(const Args& a) {
  const std::string f = a.str("--frame", "base");
  if (f == "base") return calib::MeasurementFrame::kBase;
  if (f == "tracker") return calib::MeasurementFrame::kTracker;
  throw UsageError("--frame: expected base or tracker, got '" + f + "'");
}

inline std::string column_name(int c) {
  return c < kin::kNumParams ? std::string(kin::param_name(c)) : calib::frame_column_name(c - kin::kNumParams);
}

inline std::string columns_text(const std::vector<int>& idx) {
  std::string out;
  for (int i : idx) out += (out.empty() ? "" : " ") + column_name(i);
  return out;
}

inline std::string columns_json(const std::vector<int>& idx) {
  return json_array(idx, [](int i) { return json_string(column_name(i)); });
}

// ---- commands -----------------------------------------------------------------------------------

// Identifiability is a property of the design: with errors the exact redundancies of design
// note §3 turn into near-redundancies (singular values ~1e-6 of the largest at 0.5 mm errors)
// that a rank count would take for identifiable. analyze and budget therefore work at g0.
inline kin::Geometry design_of(const Args& a) {
  kin::Geometry g = load_geometry(a);
  g.errors.setZero();
  return g;
}


}  // namespace tau::calib_tool
