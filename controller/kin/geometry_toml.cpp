// Geometry files: TOML load (with file:line errors) and save. Format: see the comment at the top
// of controller/data/tau-ref-1.toml. Not real-time.
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <toml++/toml.h>

#include "geometry_check.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/kin/params.hpp"

namespace tau::kin {
namespace {

class Parser {
 public:
  explicit Parser(std::string source) : source_(std::move(source)) {}

  Geometry run(std::string_view text) {
    toml::table root;
    try {
      root = toml::parse(text, source_);
    } catch (const toml::parse_error& e) {
      fail(e.source().begin.line, "not valid TOML: " + std::string(e.description()));
    }
    Geometry geometry;
    bool have_name = false, have_design = false, have_mode = false, have_limits = false,
         have_workspace = false;
    std::array<bool, kNumParams> seen_design{};
    std::array<bool, kNumParams> seen_errors{};
    for (auto&& [key, node] : root) {
      const std::string k(key.str());
      const int line = line_of(key);
      if (k == "name") {
        const std::optional<std::string> name = node.value<std::string>();
        if (!name || !node.is_string()) fail(line, "'name' must be a string");
        geometry.name = *name;
        have_name = true;
      } else if (k == "design") {
        require_table(node, line, "design");
        params(*node.as_table(), "", "design", geometry.nominal, seen_design);
        design_line_ = line;
        have_design = true;
      } else if (k == "errors") {
        require_table(node, line, "errors");
        params(*node.as_table(), "", "errors", geometry.errors, seen_errors);
      } else if (k == "mode") {
        require_table(node, line, "mode");
        mode(*node.as_table(), geometry);
        have_mode = true;
      } else if (k == "limits") {
        require_table(node, line, "limits");
        limits(*node.as_table(), geometry.limits);
        have_limits = true;
      } else if (k == "workspace") {
        require_table(node, line, "workspace");
        workspace(*node.as_table(), geometry.workspace);
        have_workspace = true;
      } else {
        fail(line, "unknown key '" + k +
                       "' (expected name, [design], [errors], [mode], [limits], [workspace])");
      }
    }
    if (!have_name) fail(0, "missing 'name = \"...\"'");
    if (!have_design) fail(0, "missing the [design] section (all 63 parameters)");
    if (!have_mode) fail(0, "missing the [mode] section (branches, assembly)");
    if (!have_limits) fail(0, "missing the [limits] section (theta_deg, relative_deg)");
    if (!have_workspace) fail(0, "missing the [workspace] section (radius_m, z_m, azimuth_deg)");
    std::string missing;
    int n_missing = 0;
    for (int i = 0; i < kNumParams; ++i) {
      if (!seen_design[static_cast<std::size_t>(i)]) {
        if (n_missing < 6) missing += (n_missing ? ", " : "") + std::string(param_name(i));
        ++n_missing;
      }
    }
    if (n_missing > 0) {
      fail(design_line_, "[design] is missing " + std::to_string(n_missing) + " parameter" +
                             (n_missing > 1 ? "s" : "") + ": " + missing +
                             (n_missing > 6 ? ", ..." : "") + " (every one of the 63 is required)");
    }
    if (std::optional<detail::GeometryProblem> problem = detail::find_problem(geometry)) {
      const auto it = lines_.find(problem->key);
      fail(it == lines_.end() ? 0 : it->second, problem->message);
    }
    return geometry;
  }

 private:
  [[noreturn]] void fail(std::size_t line, const std::string& message) const {
    if (line > 0) throw GeometryError(source_ + ":" + std::to_string(line) + ": " + message);
    throw GeometryError(source_ + ": " + message);
  }

  static int line_of(const toml::key& key) { return static_cast<int>(key.source().begin.line); }

  void require_table(const toml::node& node, int line, const char* what) const {
    if (!node.is_table()) fail(line, std::string("'") + what + "' must be a table ([" + what + "])");
  }

  double number(const toml::node& node, int line, const std::string& what) const {
    if (!node.is_number()) fail(line, what + " must be a number");
    const double v = node.value<double>().value_or(std::nan(""));
    if (!std::isfinite(v)) fail(line, what + " must be a finite number (got " + repr(node) + ")");
    return v;
  }

  static std::string repr(const toml::node& node) {
    const double v = node.value<double>().value_or(0.0);
    return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  }

  // Walks [section] (nested tables or dotted keys) and assigns parameters by flattened name.
  void params(const toml::table& table, const std::string& prefix, const std::string& section,
              ParamVector& out, std::array<bool, kNumParams>& seen) {
    for (auto&& [key, node] : table) {
      const std::string name = prefix.empty() ? std::string(key.str()) : prefix + "." + std::string(key.str());
      const int line = line_of(key);
      const std::optional<int> index = param_index(name);
      if (node.is_table() && !index) {
        params(*node.as_table(), name, section, out, seen);
        continue;
      }
      if (!index) {
        fail(line, "unknown parameter '" + name + "' in [" + section +
                       "] (names: arm1..3.{bx,by,bz,brx,bry,off}, link1..6.{ux,uy,uz,wx,wy,wz,L}, "
                       "tcp.{x,y,z})");
      }
      const auto i = static_cast<std::size_t>(*index);
      const std::string full_key = section + "." + name;
      if (seen[i]) {
        fail(line, "parameter '" + name + "' given twice in [" + section + "] (first at line " +
                       std::to_string(lines_[full_key]) + ")");
      }
      out[*index] = number(node, line, section + " " + name);
      seen[i] = true;
      lines_[full_key] = line;
    }
  }

  std::array<double, 2> pair(const toml::node& node, int line, const std::string& what) const {
    const toml::array* arr = node.as_array();
    if (!arr || arr->size() != 2) fail(line, what + " must be an array [min, max]");
    return {number(*arr->get(0), line, what + " min"), number(*arr->get(1), line, what + " max")};
  }

  void mode(const toml::table& table, Geometry& geometry) {
    bool have_branches = false, have_assembly = false;
    for (auto&& [key, node] : table) {
      const std::string k(key.str());
      const int line = line_of(key);
      lines_["mode." + k] = line;
      if (k == "branches") {
        const toml::array* arr = node.as_array();
        if (!arr || arr->size() != 3) fail(line, "mode.branches must be an array of 3 signs, e.g. [\"+\", \"-\", \"+\"]");
        for (std::size_t i = 0; i < 3; ++i) {
          const std::optional<std::string> s = arr->get(i)->value<std::string>();
          if (!s || !arr->get(i)->is_string() || (*s != "+" && *s != "-")) {
            fail(line, "mode.branches[" + std::to_string(i) + "] must be \"+\" or \"-\" (the sign of the acos)");
          }
          geometry.branches[i] = *s == "+" ? Branch::kPlus : Branch::kMinus;
        }
        have_branches = true;
      } else if (k == "assembly") {
        const std::optional<std::string> s = node.value<std::string>();
        if (!s || !node.is_string() || (*s != "plate-below" && *s != "plate-above")) {
          fail(line, "mode.assembly must be \"plate-below\" or \"plate-above\"");
        }
        geometry.assembly_mode = *s == "plate-below" ? AssemblyMode::kPlateBelow : AssemblyMode::kPlateAbove;
        have_assembly = true;
      } else {
        fail(line, "unknown key 'mode." + k + "' (expected branches, assembly)");
      }
    }
    if (!have_branches) fail(0, "missing mode.branches");
    if (!have_assembly) fail(0, "missing mode.assembly");
  }

  void limits(const toml::table& table, JointLimits& out) {
    bool have_theta = false, have_relative = false;
    for (auto&& [key, node] : table) {
      const std::string k(key.str());
      const int line = line_of(key);
      lines_["limits." + k] = line;
      if (k == "theta_deg") {
        const auto [lo, hi] = pair(node, line, "limits.theta_deg");
        out.theta_min_rad = lo * detail::kDegToRad;
        out.theta_max_rad = hi * detail::kDegToRad;
        have_theta = true;
      } else if (k == "relative_deg") {
        const auto [lo, hi] = pair(node, line, "limits.relative_deg");
        out.relative_min_rad = lo * detail::kDegToRad;
        out.relative_max_rad = hi * detail::kDegToRad;
        have_relative = true;
      } else {
        fail(line, "unknown key 'limits." + k + "' (expected theta_deg, relative_deg)");
      }
    }
    if (!have_theta) fail(0, "missing limits.theta_deg");
    if (!have_relative) fail(0, "missing limits.relative_deg");
  }

  void workspace(const toml::table& table, Workspace& out) {
    bool have_r = false, have_z = false, have_az = false;
    for (auto&& [key, node] : table) {
      const std::string k(key.str());
      const int line = line_of(key);
      lines_["workspace." + k] = line;
      if (k == "radius_m") {
        const auto [lo, hi] = pair(node, line, "workspace.radius_m");
        out.radius_min_m = lo;
        out.radius_max_m = hi;
        have_r = true;
      } else if (k == "z_m") {
        const auto [lo, hi] = pair(node, line, "workspace.z_m");
        out.z_min_m = lo;
        out.z_max_m = hi;
        have_z = true;
      } else if (k == "azimuth_deg") {
        const auto [lo, hi] = pair(node, line, "workspace.azimuth_deg");
        out.azimuth_min_rad = lo * detail::kDegToRad;
        out.azimuth_max_rad = hi * detail::kDegToRad;
        have_az = true;
      } else {
        fail(line, "unknown key 'workspace." + k + "' (expected radius_m, z_m, azimuth_deg)");
      }
    }
    if (!have_r) fail(0, "missing workspace.radius_m");
    if (!have_z) fail(0, "missing workspace.z_m");
    if (!have_az) fail(0, "missing workspace.azimuth_deg");
  }

  std::string source_;
  std::map<std::string, int> lines_;
  int design_line_ = 0;
};

// Shortest decimal that parses back to exactly v; always a TOML float.
std::string number_text(double v) {
  std::array<char, 64> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  std::string s(buf.data(), res.ptr);
  if (s.find_first_of(".en") == std::string::npos) s += ".0";
  return s;
}

// Degrees text whose parse * kDegToRad gives back exactly rad (when such a short text exists).
std::string degree_text(double rad) {
  const double deg = rad / detail::kDegToRad;
  for (int precision = 12; precision <= 17; ++precision) {
    std::array<char, 64> buf{};
    const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), deg,
                                   std::chars_format::general, precision);
    const std::string s(buf.data(), res.ptr);
    if (std::strtod(s.c_str(), nullptr) * detail::kDegToRad == rad) {
      return s.find_first_of(".en") == std::string::npos ? s + ".0" : s;
    }
  }
  return number_text(deg);
}

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    out += c;
  }
  return out + "\"";
}

void write_params(std::ostringstream& out, const char* section, const ParamVector& values,
                  bool only_nonzero) {
  std::string current_item;
  for (int i = 0; i < kNumParams; ++i) {
    if (only_nonzero && values[i] == 0.0) continue;
    const std::string_view name = param_name(i);
    const std::size_t dot = name.find('.');
    const std::string item(name.substr(0, dot));
    if (item != current_item) {
      out << "\n[" << section << "." << item << "]\n";
      current_item = item;
    }
    out << name.substr(dot + 1) << " = " << number_text(values[i]) << "\n";
  }
}

}  // namespace

Geometry parse_geometry(std::string_view toml_text, const std::string& source_name) {
  return Parser(source_name).run(toml_text);
}

Geometry load_geometry(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    throw GeometryError(file.string() + ": cannot open the geometry file (check the path)");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw GeometryError(file.string() + ": cannot read the geometry file");
  return parse_geometry(text.str(), file.string());
}

std::string to_toml(const Geometry& geometry, std::string_view comment) {
  std::ostringstream out;
  if (!comment.empty()) {
    std::istringstream lines{std::string(comment)};
    for (std::string line; std::getline(lines, line);) out << "# " << line << "\n";
  }
  out << "# Geometry file; format: see controller/data/tau-ref-1.toml.\n\n";
  out << "name = " << quoted(geometry.name) << "\n";
  write_params(out, "design", geometry.nominal, false);
  write_params(out, "errors", geometry.errors, true);
  out << "\n[mode]\nbranches = [";
  for (std::size_t i = 0; i < 3; ++i) {
    out << (i ? ", " : "") << (geometry.branches[i] == Branch::kPlus ? "\"+\"" : "\"-\"");
  }
  out << "]\nassembly = "
      << (geometry.assembly_mode == AssemblyMode::kPlateBelow ? "\"plate-below\"" : "\"plate-above\"")
      << "\n\n[limits]\ntheta_deg = [" << degree_text(geometry.limits.theta_min_rad) << ", "
      << degree_text(geometry.limits.theta_max_rad) << "]\nrelative_deg = ["
      << degree_text(geometry.limits.relative_min_rad) << ", "
      << degree_text(geometry.limits.relative_max_rad) << "]\n\n[workspace]\nradius_m = ["
      << number_text(geometry.workspace.radius_min_m) << ", "
      << number_text(geometry.workspace.radius_max_m) << "]\nz_m = ["
      << number_text(geometry.workspace.z_min_m) << ", " << number_text(geometry.workspace.z_max_m)
      << "]\nazimuth_deg = [" << degree_text(geometry.workspace.azimuth_min_rad) << ", "
      << degree_text(geometry.workspace.azimuth_max_rad) << "]\n";
  return out.str();
}

void save_geometry(const Geometry& geometry, const std::filesystem::path& file,
                   std::string_view comment) {
  const std::string text = to_toml(geometry, comment);
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw GeometryError(file.string() + ": cannot create the geometry file");
  out << text;
  out.close();
  if (!out) throw GeometryError(file.string() + ": cannot write the geometry file");
}

}  // namespace tau::kin
