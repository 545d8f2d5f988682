// tau-kin: the kinematic model from the command line. A thin layer over tau::kin:
// parse arguments, call the library, print a table or JSON. Any bad input: one line on stderr
// and a non-zero exit (2 = usage, 1 = the model refused: unreachable, no convergence, bad file).
#include <array>
#include <numbers>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "tau/cli/args.hpp"
#include "tau/comp/compensation.hpp"
#include "tau/kin/kinematics.hpp"

namespace {

using namespace tau::kin;

// ---- errors ---------------------------------------------------------------------------------

using tau::cli::UsageError;
struct ModelError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// ---- options --------------------------------------------------------------------------------

struct Options {
  std::string command;
  std::string geometry_file;                         // empty: the embedded tau-ref-1
  std::vector<std::pair<std::string, double>> adds;  // --add NAME=DELTA
  bool json = false;
  bool paper = false;
  std::string table_file;  // ik --table: compensated inverse of the real robot
  std::string batch_file;  // ik, fk, fk-full --batch: one point a line, CSV out
  std::vector<std::string> positional;
};

double parse_number(std::string_view text, const std::string& what) {
  return tau::cli::parse_number(what, text);
}

/// The commands and options; values land in `o`.
tau::cli::Parser make_parser(Options& o) {
  tau::cli::Parser p(
      "tau-kin", "tau-kin COMMAND [ARGS] [--geometry FILE] [--add NAME=DELTA]... [--json]",
      "The TAU kinematic model (shared/design/kinematics.md). SI units: m, rad.");
  p.command("params", "", 0, "the 63 parameters: names, nominal design, errors")
      .command("ik", "X Y Z", tau::cli::kAnyArity,  // 3, or none with --batch
               "nominal inverse kinematics: TCP [m] -> joint angles [rad] (design only; errors unused)")
      .command("fk", "T1 T2 T3", tau::cli::kAnyArity,
               "nominal forward kinematics: joint angles [rad] -> TCP [m] (design only; errors unused)")
      .command("fk-full", "T1 T2 T3", tau::cli::kAnyArity,
               "full-model forward kinematics (design + errors, Newton-Raphson): TCP and pose")
      .command("jacobian", "T1 T2 T3", 3,
               "pose (6x63) and TCP (3x63) sensitivity to the parameters at the full-model pose")
      .command("approx", "T1 T2 T3", tau::cli::kAnyArity,  // 3, or none with --paper
               "Jacobian approximation (J at the design) vs Newton-Raphson: TCP difference");
  p.string("--geometry", "FILE", o.geometry_file,
           "geometry file (default: the embedded tau-ref-1)");
  p.option("--add", "NAME=DELTA",
           [&o](std::string_view v) {
             const std::size_t eq = v.find('=');
             if (eq == std::string_view::npos || eq == 0) {
               throw UsageError("--add: expected NAME=DELTA, got '" + std::string(v) + "'");
             }
             const std::string name(v.substr(0, eq));
             if (!param_index(name)) {
               throw UsageError("--add: unknown parameter '" + name + "' (see `tau-kin params`)");
             }
             o.adds.emplace_back(name, parse_number(v.substr(eq + 1), "--add " + name));
           },
           "add DELTA [m or rad] to the error of parameter NAME (repeatable; the real robot)")
      .repeatable();
  p.flag("--json", o.json, "print JSON instead of a table");
  p.flag("--paper", o.paper, "approx: the paper's experiment (1 mm on link1.L, Table 4)")
      .only_for({"approx"});
  p.string("--table", "FILE", o.table_file,
           "ik: compensated inverse with this table (from `tau-calib table`) for the real robot "
           "(--geometry + --add); the table must belong to that geometry")
      .only_for({"ik"});
  p.string("--batch", "FILE", o.batch_file,
           "ik, fk, fk-full: instead of one point, every line of FILE ('-' = stdin): three "
           "numbers separated by commas or blanks; a first line that is not numbers (a header), "
           "empty lines and '#' comments are skipped. Prints CSV, a row per point in order: "
           "theta1,theta2,theta3 (ik) or x,y,z (fk, fk-full); a point that fails stops with "
           "FILE:LINE and the reason")
      .only_for({"ik", "fk", "fk-full"});
  return p;
}

Vec3 positional_vec3(const Options& o, const char* n0, const char* n1, const char* n2) {
  const char* names[3] = {n0, n1, n2};
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    v[i] = parse_number(o.positional[static_cast<std::size_t>(i)], o.command + " " + names[i]);
  }
  return v;
}
Vec3 joints(const Options& o) { return positional_vec3(o, "T1", "T2", "T3"); }

Geometry geometry_of(const Options& o) {
  Geometry geo = load_geometry_or_reference(o.geometry_file);
  for (const auto& [name, delta] : o.adds) geo.add_error(name, delta);
  validate(geo);  // e.g. an --add that makes a link length <= 0
  return geo;
}

// ---- output ---------------------------------------------------------------------------------

std::string num(double v) {
  std::array<char, 64> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), res.ptr);
}

template <typename Vector>
std::string json_array(const Vector& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) s += ',';
    s += num(v[i]);
  }
  return s + "]";
}

template <typename Matrix>
std::string json_rows(const Matrix& m) {
  std::string s = "[";
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    if (r) s += ',';
    s += json_array(Eigen::Matrix<double, 1, kNumParams>(m.row(r)));
  }
  return s + "]";
}

std::string json_names() {
  std::string s = "[";
  for (int i = 0; i < kNumParams; ++i) {
    if (i) s += ',';
    s += '"';
    s += param_name(i);
    s += '"';
  }
  return s + "]";
}

std::string fixed(double v, int precision, int width = 0) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%*.*f", width, precision, v);
  return buf;
}

constexpr const char* kPoseNames[6] = {"px", "py", "pz", "alpha", "beta", "gamma"};
constexpr const char* kPoseUnits[6] = {"m", "m", "m", "rad", "rad", "rad"};

void print_pose_table(std::ostream& out, const Pose& pose) {
  for (int i = 0; i < 6; ++i) {
    out << "  " << std::string(kPoseNames[i]) + std::string(8 - std::string(kPoseNames[i]).size(), ' ')
        << fixed(pose[i], 12, 16) << " " << kPoseUnits[i] << "\n";
  }
}

void print_tcp_table(std::ostream& out, const Vec3& tcp) {
  const char* names[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) out << "  " << names[i] << "       " << fixed(tcp[i], 12, 16) << " m\n";
}

// ---- commands -------------------------------------------------------------------------------

void cmd_params(const Options& o, std::ostream& out) {
  const Geometry geo = geometry_of(o);
  if (o.json) {
    out << "{\"names\":" << json_names() << ",\"nominal\":" << json_array(geo.nominal)
        << ",\"errors\":" << json_array(geo.errors) << "}\n";
    return;
  }
  out << "geometry " << geo.name << "\n\n  #  name        nominal          error            unit\n";
  for (int i = 0; i < kNumParams; ++i) {
    std::string name(param_name(i));
    name.resize(10, ' ');
    out << "  " << fixed(i, 0, 2) << " " << name << fixed(geo.nominal[i], 9, 13) << "  "
        << fixed(geo.errors[i], 9, 15) << "  " << (param_is_angle(i) ? "rad" : "m") << "\n";
  }
}

void cmd_ik_compensated(const Options& o, const Geometry& geo, const Vec3& x, std::ostream& out) {
  tau::comp::Table table;
  try {
    table = tau::comp::load_table(o.table_file, geo);
  } catch (const std::exception& e) {
    throw ModelError(std::string("ik --table: ") + e.what());
  }
  Vec3 theta;
  const tau::comp::CompStatus st = tau::comp::compensated_ik(table, geo, x, theta);
  if (st != tau::comp::CompStatus::kOk) {
    throw ModelError("ik --table: target (" + num(x[0]) + ", " + num(x[1]) + ", " + num(x[2]) +
                     ") m: " + tau::comp::to_string(st));
  }
  // Check against the exact model of the real robot: where do these joints put its TCP?
  const FullFkResult real = full_fk(geo, theta);
  const double residual_m = real.status == Status::kOk ? (real.tcp_m - x).norm() : NAN;
  if (o.json) {
    out << "{\"theta\":" << json_array(theta) << ",\"compensated\":true,\"residual_um\":"
        << num(residual_m * 1e6) << "}\n";
    return;
  }
  out << "compensated IK of TCP (" << num(x[0]) << ", " << num(x[1]) << ", " << num(x[2])
      << ") m on the real robot (" << geo.name << " + errors, table " << o.table_file << ")\n";
  for (int i = 0; i < 3; ++i) {
    out << "  theta" << i + 1 << "  " << fixed(theta[i], 12, 16) << " rad  "
        << fixed(theta[i] * 180.0 / std::numbers::pi, 6, 12) << " deg\n";
  }
  out << "  full-model TCP at these joints misses the target by " << fixed(residual_m * 1e6, 4, 0)
      << " um\n";
}

void cmd_ik(const Options& o, std::ostream& out) {
  const Geometry geo = geometry_of(o);
  const Vec3 x = positional_vec3(o, "X", "Y", "Z");
  if (!o.table_file.empty()) return cmd_ik_compensated(o, geo, x, out);
  const IkResult r = nominal_ik(geo, x);
  if (r.status != Status::kOk) {
    throw ModelError("ik: target (" + num(x[0]) + ", " + num(x[1]) + ", " + num(x[2]) +
                     ") m: " + to_string(r.status) +
                     (r.status == Status::kOutsideJointLimits ? "" : " for the nominal design"));
  }
  if (o.json) {
    out << "{\"theta\":" << json_array(r.theta_rad) << "}\n";
    return;
  }
  out << "nominal IK of TCP (" << num(x[0]) << ", " << num(x[1]) << ", " << num(x[2]) << ") m\n";
  for (int i = 0; i < 3; ++i) {
    out << "  theta" << i + 1 << "  " << fixed(r.theta_rad[i], 12, 16) << " rad  "
        << fixed(r.theta_rad[i] * 180.0 / std::numbers::pi, 6, 12) << " deg\n";
  }
}

void cmd_fk(const Options& o, std::ostream& out) {
  const Geometry geo = geometry_of(o);
  const Vec3 theta = joints(o);
  const FkResult r = nominal_fk(geo, theta);
  if (r.status != Status::kOk) throw ModelError(std::string("fk: joint angles: ") + to_string(r.status));
  if (o.json) {
    out << "{\"tcp\":" << json_array(r.tcp_m) << "}\n";
    return;
  }
  out << "nominal FK, TCP:\n";
  print_tcp_table(out, r.tcp_m);
}

FullFkResult solve_full(const Geometry& geo, const Vec3& theta, const std::string& what) {
  FullFkResult r = full_fk(geo, theta);
  if (r.status != Status::kOk) {
    throw ModelError(what + ": full-model forward kinematics: " + to_string(r.status) +
                     (r.status == Status::kNoConvergence ? " (residual " + num(r.residual_m) + " m)" : ""));
  }
  return r;
}

void cmd_fk_full(const Options& o, std::ostream& out) {
  const Geometry geo = geometry_of(o);
  const FullFkResult r = solve_full(geo, joints(o), "fk-full");
  if (o.json) {
    out << "{\"tcp\":" << json_array(r.tcp_m) << ",\"pose\":" << json_array(r.pose)
        << ",\"iterations\":" << r.iterations << ",\"residual\":" << num(r.residual_m) << "}\n";
    return;
  }
  out << "full-model FK (Newton-Raphson: " << r.iterations << " iterations, residual "
      << num(r.residual_m) << " m)\nTCP:\n";
  print_tcp_table(out, r.tcp_m);
  out << "plate pose:\n";
  print_pose_table(out, r.pose);
}

void cmd_jacobian(const Options& o, std::ostream& out) {
  const Geometry geo = geometry_of(o);
  const Vec3 theta = joints(o);
  const FullFkResult r = solve_full(geo, theta, "jacobian");
  Mat6xP pose_j;
  Mat3xP tcp_j;
  const Status s = sensitivity(geo.actual(), theta, r.pose, pose_j, tcp_j);
  if (s != Status::kOk) throw ModelError(std::string("jacobian: ") + to_string(s));
  if (o.json) {
    out << "{\"names\":" << json_names() << ",\"pose\":" << json_rows(pose_j)
        << ",\"tcp\":" << json_rows(tcp_j) << "}\n";
    return;
  }
  out << "sensitivity at the full-model pose (d pose / d g, d TCP / d g)\n"
      << "  name           d px        d py        d pz      d alpha      d beta     d gamma"
         "   |   d tcp.x     d tcp.y     d tcp.z\n";
  for (int i = 0; i < kNumParams; ++i) {
    std::string name(param_name(i));
    name.resize(10, ' ');
    out << "  " << name;
    for (int k = 0; k < 6; ++k) out << fixed(pose_j(k, i), 6, 12);
    out << "   |";
    for (int k = 0; k < 3; ++k) out << fixed(tcp_j(k, i), 6, 12);
    out << "\n";
  }
}

struct Comparison {
  Approximation approx;
  FullFkResult exact;
  double difference_um;
};

Comparison compare(const Geometry& geo, const Vec3& theta) {
  Comparison c{jacobian_approximation(geo, theta), solve_full(geo, theta, "approx"), 0.0};
  if (c.approx.status != Status::kOk) {
    throw ModelError(std::string("approx: Jacobian approximation: ") + to_string(c.approx.status));
  }
  c.difference_um = (c.approx.tcp_m - c.exact.tcp_m).norm() * 1e6;
  return c;
}

void cmd_approx(const Options& o, std::ostream& out) {
  Geometry geo = geometry_of(o);
  if (!o.paper) {
    const Comparison c = compare(geo, joints(o));
    if (o.json) {
      out << "{\"difference_um\":" << num(c.difference_um) << ",\"jacobian\":{\"tcp\":"
          << json_array(c.approx.tcp_m) << ",\"pose\":" << json_array(c.approx.pose)
          << "},\"newton\":{\"tcp\":" << json_array(c.exact.tcp_m) << ",\"pose\":"
          << json_array(c.exact.pose) << ",\"iterations\":" << c.exact.iterations << "}}\n";
      return;
    }
    out << "Jacobian approximation (J at the design) vs Newton-Raphson\n"
        << "            Jacobian          Newton-Raphson    J - N\n";
    const char* names[3] = {"tcp x", "tcp y", "tcp z"};
    for (int i = 0; i < 3; ++i) {
      out << "  " << names[i] << "   " << fixed(c.approx.tcp_m[i], 12, 16) << "  "
          << fixed(c.exact.tcp_m[i], 12, 16) << "  " << fixed((c.approx.tcp_m[i] - c.exact.tcp_m[i]) * 1e6, 4, 9)
          << " um\n";
    }
    for (int i = 0; i < 6; ++i) {
      std::string n(kPoseNames[i]);
      n.resize(7, ' ');
      out << "  " << n << " " << fixed(c.approx.pose[i], 12, 16) << "  " << fixed(c.exact.pose[i], 12, 16)
          << "  " << fixed((c.approx.pose[i] - c.exact.pose[i]) * 1e6, 4, 9)
          << (i < 3 ? " um\n" : " urad\n");
    }
    out << "TCP difference: " << fixed(c.difference_um, 4) << " um\n";
    return;
  }
  // The paper's experiment (§7, Appendix C / Table 4): 1 mm on link1.L (on top of the errors
  // given), three joint configurations.
  geo.add_error("link1.L", 1e-3);
  const std::array<Vec3, 3> configs_deg = {Vec3(0.0, 0.0, 0.0), Vec3(3.75, 3.75, 2.0),
                                           Vec3(7.5, 7.5, 4.0)};
  std::vector<Comparison> rows;
  rows.reserve(configs_deg.size());
  for (const Vec3& deg : configs_deg) rows.push_back(compare(geo, deg * (std::numbers::pi / 180.0)));
  if (o.json) {
    out << "{\"experiment\":\"link1.L += 0.001 m\",\"geometry\":\"" << geo.name << "\",\"rows\":[";
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const Comparison& c = rows[k];
      out << (k ? "," : "") << "{\"theta_deg\":" << json_array(configs_deg[k])
          << ",\"difference_um\":" << num(c.difference_um) << ",\"jacobian\":{\"tcp\":"
          << json_array(c.approx.tcp_m) << ",\"pose\":" << json_array(c.approx.pose)
          << "},\"newton\":{\"tcp\":" << json_array(c.exact.tcp_m) << ",\"pose\":"
          << json_array(c.exact.pose) << ",\"iterations\":" << c.exact.iterations << "}}";
    }
    out << "],\"difference_um\":" << num(rows[0].difference_um) << "}\n";
    return;
  }
  out << "Table 4 at " << geo.name << ": 1 mm error on link1.L, Jacobian approximation vs "
         "Newton-Raphson\n\n"
      << "  drive angles [deg]       TCP pose   Jacobian           Newton-Raphson     error J - N\n";
  const char* comp[6] = {"X [mm]", "Y [mm]", "Z [mm]", "afa [rad]", "bta [rad]", "gma [rad]"};
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Comparison& c = rows[k];
    for (int i = 0; i < 6; ++i) {
      std::string label;
      if (i == 0) {
        label = "j1=" + fixed(configs_deg[k][0], 2) + " j2=" + fixed(configs_deg[k][1], 2) +
                " j3=" + fixed(configs_deg[k][2], 2);
      }
      label.resize(25, ' ');
      std::string name(comp[i]);
      name.resize(10, ' ');
      const double a = i < 3 ? c.approx.tcp_m[i] * 1e3 : c.approx.pose[i];
      const double n = i < 3 ? c.exact.tcp_m[i] * 1e3 : c.exact.pose[i];
      char line[160];
      std::snprintf(line, sizeof line, "%+.9e   %+.9e   %+10.4f %s", a, n,
                    i < 3 ? (a - n) * 1e3 : (a - n) * 1e6, i < 3 ? "um" : "urad");
      out << "  " << label << name << " " << line << "\n";
    }
    out << "  " << std::string(25, ' ') << "|TCP J - N| = " << fixed(c.difference_um, 4) << " um\n\n";
  }
}

/// One point of a --batch file, or nothing for a line to skip (header, empty, comment).
std::optional<Vec3> batch_point(std::string line, bool first, const std::string& where) {
  if (const std::size_t hash = line.find('#'); hash != std::string::npos) line.erase(hash);
  for (char& c : line) {
    if (c == ',' || c == '\t' || c == '\r') c = ' ';
  }
  std::vector<std::string> fields;
  std::istringstream in(line);
  for (std::string f; in >> f;) fields.push_back(f);
  if (fields.empty()) return std::nullopt;
  const auto numeric = [](const std::string& f) {
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
    return ec == std::errc() && ptr == f.data() + f.size();
  };
  if (first && !numeric(fields[0])) return std::nullopt;  // a header line
  if (fields.size() != 3) {
    throw ModelError(where + ": expected 3 numbers, got " + std::to_string(fields.size()) +
                     " fields");
  }
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    const std::string& f = fields[static_cast<std::size_t>(i)];
    if (!numeric(f)) throw ModelError(where + ": '" + f + "' is not a number");
    std::from_chars(f.data(), f.data() + f.size(), v[i]);
    if (!std::isfinite(v[i])) throw ModelError(where + ": '" + f + "' is not finite");
  }
  return v;
}

/// ik, fk, fk-full over every point of --batch FILE: CSV rows in input order.
void cmd_batch(const Options& o, std::ostream& out) {
  const Geometry geo = geometry_of(o);
  std::ifstream file;
  if (o.batch_file != "-") {
    file.open(o.batch_file);
    if (!file) throw ModelError("--batch: cannot open '" + o.batch_file + "'");
  }
  std::istream& in = o.batch_file == "-" ? std::cin : file;
  const std::string name = o.batch_file == "-" ? std::string("<stdin>") : o.batch_file;
  std::optional<tau::comp::Table> table;
  if (!o.table_file.empty()) {
    try {
      table = tau::comp::load_table(o.table_file, geo);
    } catch (const std::exception& e) {
      throw ModelError(std::string("ik --table: ") + e.what());
    }
  }
  out << (o.command == "ik" ? "theta1,theta2,theta3\n" : "x,y,z\n");
  std::string line;
  bool first = true;
  for (long number = 1; std::getline(in, line); ++number) {
    const std::string where = name + ":" + std::to_string(number);
    const std::optional<Vec3> p = batch_point(line, first, where);
    first = false;
    if (!p) continue;
    Vec3 r;
    if (o.command == "ik" && table) {
      const tau::comp::CompStatus st = tau::comp::compensated_ik(*table, geo, *p, r);
      if (st != tau::comp::CompStatus::kOk) throw ModelError(where + ": " + tau::comp::to_string(st));
    } else if (o.command == "ik") {
      const IkResult k = nominal_ik(geo, *p);
      if (k.status != Status::kOk) throw ModelError(where + ": " + to_string(k.status));
      r = k.theta_rad;
    } else if (o.command == "fk") {
      const FkResult k = nominal_fk(geo, *p);
      if (k.status != Status::kOk) throw ModelError(where + ": " + to_string(k.status));
      r = k.tcp_m;
    } else {
      r = solve_full(geo, *p, where).tcp_m;
    }
    out << num(r[0]) << ',' << num(r[1]) << ',' << num(r[2]) << '\n';
  }
  if (in.bad()) throw ModelError("--batch: read error on '" + name + "'");
}

int run(int argc, char** argv) {
  Options o;
  tau::cli::Parser parser = make_parser(o);
  const tau::cli::Parsed args = parser.parse(argc, argv);
  if (args.help) {
    std::cout << parser.help(args.command);
    return 0;
  }
  o.command = args.command;
  o.positional = args.positional;
  if (o.command == "ik" || o.command == "fk" || o.command == "fk-full") {
    const std::size_t want = o.batch_file.empty() ? 3 : 0;
    if (o.positional.size() != want) {
      const std::string got = ", got " + std::to_string(o.positional.size());
      throw UsageError(o.batch_file.empty()
                           ? o.command + " takes 3 arguments " +
                                 (o.command == "ik" ? "X Y Z" : "T1 T2 T3") + got
                           : o.command + " --batch takes no point arguments" + got);
    }
  }
  if (o.command == "approx") {
    const std::size_t want = o.paper ? 0 : 3;
    if (o.positional.size() != want) {
      const std::string got = ", got " + std::to_string(o.positional.size());
      throw UsageError(o.paper ? "approx --paper takes no arguments" + got
                               : "approx takes 3 arguments T1 T2 T3" + got);
    }
  }
  std::ostringstream out;  // print only when the whole command succeeded
  if (!o.batch_file.empty()) {
    cmd_batch(o, out);
  } else if (o.command == "params") {
    cmd_params(o, out);
  } else if (o.command == "ik") {
    cmd_ik(o, out);
  } else if (o.command == "fk") {
    cmd_fk(o, out);
  } else if (o.command == "fk-full") {
    cmd_fk_full(o, out);
  } else if (o.command == "jacobian") {
    cmd_jacobian(o, out);
  } else if (o.command == "approx") {
    cmd_approx(o, out);
  }
  std::cout << out.str() << std::flush;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const UsageError& e) {
    return tau::cli::usage_error("tau-kin", e);
  } catch (const GeometryError& e) {
    std::cerr << "tau-kin: " << e.what() << "\n";
    return 1;
  } catch (const ModelError& e) {
    std::cerr << "tau-kin: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "tau-kin: " << e.what() << "\n";
    return 1;
  }
}
