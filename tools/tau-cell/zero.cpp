#include "tau-cell/zero.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <regex>
#include <sstream>

#include "tau/canopen/frames.hpp"
#include "tau/dds/names.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/loop/arm.hpp"
#include "tau/loop/command_checks.hpp"
#include "tau/service/config.hpp"

namespace tau::cell {
namespace {

constexpr std::string_view kKey = "zero_offset_counts";

std::string offsets_value(const std::array<std::int32_t, 3>& o) {
  return "[ " + std::to_string(o[0]) + ", " + std::to_string(o[1]) + ", " + std::to_string(o[2]) +
         " ]";
}

/// The file's lines, each with its line ending (the last may have none).
std::vector<std::string> split_lines(std::string_view text) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t nl = text.find('\n', start);
    const std::size_t end = nl == std::string_view::npos ? text.size() : nl + 1;
    lines.emplace_back(text.substr(start, end - start));
    start = end;
  }
  return lines;
}

/// The line ending of `line` ("\r\n", "\n" or none) and the line without it.
std::pair<std::string, std::string> cut_ending(const std::string& line) {
  std::size_t n = line.size();
  if (n > 0 && line[n - 1] == '\n') --n;
  if (n > 0 && line[n - 1] == '\r') --n;
  return {line.substr(0, n), line.substr(n)};
}

/// The key's line with a new value; its comment stays in its column when the value leaves room.
std::string edit_line(const std::string& line, const std::array<std::int32_t, 3>& offsets) {
  const auto [body, ending] = cut_ending(line);
  static const std::regex kLine(R"(^(\s*zero_offset_counts\s*=\s*)\[[^\]#"']*\](\s*)(#.*)?$)");
  std::smatch m;
  if (!std::regex_match(body, m, kLine)) {
    throw ZeroError(
        "[drives] zero_offset_counts is not an array of numbers on one line: give it as "
        "`zero_offset_counts = [ 0, 0, 0 ]` and run zero again");
  }
  std::string out = m[1].str() + offsets_value(offsets);
  if (m[3].matched) {
    const auto column = static_cast<std::size_t>(m.position(3));
    out += out.size() + 1 <= column ? std::string(column - out.size(), ' ') : " ";
    out += m[3].str();
  }
  return out + ending;
}

bool is_header(const std::string& line) {
  const std::size_t p = line.find_first_not_of(" \t");
  return p != std::string::npos && line[p] == '[';
}

bool is_drives_header(const std::string& line) {
  static const std::regex kDrives(R"(^\s*\[\s*drives\s*\]\s*(#.*)?\r?\n?$)");
  return std::regex_match(line, kDrives);
}

bool is_key_line(const std::string& line) {
  static const std::regex kKeyLine(R"(^\s*["']?zero_offset_counts["']?\s*=.*\n?$)");
  return std::regex_match(line, kKeyLine);
}

std::string one_line(const std::string& what) {
  std::string s = what;
  for (char& c : s) {
    if (c == '\n') c = ' ';
  }
  return s;
}

}  // namespace

std::int64_t raw_counts(double theta_rad, const canopen::AxisScale& scale) noexcept {
  return static_cast<std::int64_t>(std::llround(theta_rad * scale.counts_per_rad +
                                                static_cast<double>(scale.zero_offset_counts)));
}

std::int32_t zero_offset_for(std::int64_t raw, double theta_ref_rad, double counts_per_rad,
                             int arm) {
  const double offset = static_cast<double>(raw) - std::nearbyint(theta_ref_rad * counts_per_rad);
  if (!(offset >= -2147483648.0 && offset <= 2147483647.0)) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "arm %d: the offset %.0f counts does not fit int32 (drive at %lld counts, "
                  "reference %.3f deg)",
                  arm, offset, static_cast<long long>(raw), theta_ref_rad * 180.0 / M_PI);
    throw ZeroError(b);
  }
  return static_cast<std::int32_t>(offset);
}

void check_zero_sample(const tau_msg_RobotState& s) {
  if (s.mode != tau_msg_MODE_DISABLED && s.mode != tau_msg_MODE_HOLDING) {
    throw ZeroError(std::string("the robot is ") + tau::dds::mode_name(s.mode) +
                    ": zero it at rest (disabled or holding)");
  }
  for (int i = 0; i < 3; ++i) {
    const std::string arm = "arm " + std::to_string(i + 1);
    if (!std::isfinite(s.joint_actual_rad[i])) {
      throw ZeroError(arm + ": the drive reports no valid position");
    }
    const cia402::PowerState p = cia402::decode_power_state(s.drive_state[i]);
    char sw[8];
    std::snprintf(sw, sizeof sw, "0x%04X", static_cast<unsigned>(s.drive_state[i]));
    if (p == cia402::PowerState::kNotReadyToSwitchOn || p == cia402::PowerState::kUnknown) {
      throw ZeroError(arm + ": the drive reports no valid position (statusword " + sw +
                      ", not ready)");
    }
    if (p == cia402::PowerState::kFault || p == cia402::PowerState::kFaultReactionActive) {
      throw ZeroError(arm + ": the drive is in Fault (statusword " + sw +
                      "): clear it (tau-cell reset) and zero again");
    }
  }
}

std::string with_zero_offsets(std::string_view text, const std::array<std::int32_t, 3>& offsets) {
  std::vector<std::string> lines = split_lines(text);
  std::size_t header = lines.size();
  std::vector<std::size_t> keys;
  bool in_drives = false;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (is_header(lines[i])) {
      in_drives = is_drives_header(lines[i]);
      if (in_drives) header = i;
    } else if (in_drives && is_key_line(lines[i])) {
      keys.push_back(i);
    }
  }
  if (keys.size() > 1) throw ZeroError("[drives] zero_offset_counts is given twice");
  if (keys.size() == 1) {
    lines[keys[0]] = edit_line(lines[keys[0]], offsets);
  } else {
    const std::string line = std::string(kKey) + " = " + offsets_value(offsets);
    if (header < lines.size()) {
      const std::string ending = cut_ending(lines[header]).second;
      if (ending.empty()) lines[header] += "\n";
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(header) + 1,
                   line + (ending.empty() ? "\n" : ending));
    } else {
      if (!lines.empty() && cut_ending(lines.back()).second.empty()) lines.back() += "\n";
      lines.push_back("\n[drives]\n" + line + "\n");
    }
  }
  std::string out;
  for (const std::string& l : lines) out += l;
  return out;
}

ZeroPlan plan_zero(const std::string& path, std::string_view text,
                   const std::vector<tau_msg_RobotState>& samples,
                   const std::array<double, 3>& pose_rad) {
  if (samples.empty()) throw ZeroError("no state sample");
  service::ServiceConfig config;
  try {
    config = service::parse_config(text, path);
  } catch (const std::exception& e) {
    throw ZeroError(one_line(e.what()));
  }
  ZeroPlan plan;
  for (const tau_msg_RobotState& s : samples) check_zero_sample(s);
  for (int i = 0; i < 3; ++i) {
    const canopen::AxisScale& scale = config.master.drives[i].scale;
    std::int64_t lo = INT64_MAX;
    std::int64_t hi = INT64_MIN;
    double sum = 0.0;
    for (const tau_msg_RobotState& s : samples) {
      const std::int64_t c = raw_counts(s.joint_actual_rad[i], scale);
      lo = std::min(lo, c);
      hi = std::max(hi, c);
      sum += static_cast<double>(c);
    }
    if (static_cast<double>(hi - lo) > kZeroMaxSpreadRad * scale.counts_per_rad) {
      throw ZeroError("arm " + std::to_string(i + 1) + " moved by " + std::to_string(hi - lo) +
                      " counts while it was read: zero it at rest");
    }
    plan.raw_counts[i] = std::llround(sum / static_cast<double>(samples.size()));
    plan.read_rad[i] = samples.back().joint_actual_rad[i];
    plan.old_offsets[i] = scale.zero_offset_counts;
    plan.new_offsets[i] =
        zero_offset_for(plan.raw_counts[i], pose_rad[i], scale.counts_per_rad, i + 1);
  }
  const kin::Geometry geometry = kin::load_geometry_or_reference(config.robot.geometry);
  const loop::Arm arm(geometry, nullptr);
  const kin::Vec3 pose(pose_rad[0], pose_rad[1], pose_rad[2]);
  if (const char* why = loop::check_actual_pose(config.controller, arm, pose)) {
    throw ZeroError(std::string("the reference pose would be refused at ENABLE: ") + why);
  }
  plan.text = with_zero_offsets(text, plan.new_offsets);
  // The edit changes that one key and nothing else, or nothing is written.
  service::ServiceConfig back;
  try {
    back = service::parse_config(plan.text, path);
  } catch (const std::exception& e) {
    throw ZeroError("the new offsets would not load: " + one_line(e.what()));
  }
  for (int i = 0; i < 3; ++i) {
    config.master.drives[i].scale.zero_offset_counts = plan.new_offsets[i];
  }
  if (service::print_config(back) != service::print_config(config)) {
    throw ZeroError(path + ": cannot edit [drives] zero_offset_counts safely here: set it by hand");
  }
  return plan;
}

void replace_file(const std::string& path, const std::string& text) {
  std::error_code ec;
  const std::filesystem::path target = std::filesystem::canonical(path, ec);
  if (ec) throw ZeroError(path + ": " + ec.message());
  struct stat st {};
  if (::stat(target.c_str(), &st) != 0) throw ZeroError(path + ": " + std::strerror(errno));
  std::string tmp = target.string() + ".zero-XXXXXX";
  const int fd = ::mkstemp(tmp.data());
  if (fd < 0) {
    throw ZeroError("cannot create a file next to " + target.string() + ": " +
                    std::strerror(errno));
  }
  const auto fail = [&](const char* what) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    throw ZeroError(std::string(what) + " " + tmp + ": " + std::strerror(err));
  };
  if (::fchmod(fd, st.st_mode & 07777) != 0) fail("cannot set the permissions of");
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) fail("cannot write");
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) fail("cannot sync");
  if (::close(fd) != 0) {
    ::unlink(tmp.c_str());
    throw ZeroError("cannot write " + tmp + ": " + std::strerror(errno));
  }
  if (::rename(tmp.c_str(), target.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw ZeroError("cannot replace " + target.string() + ": " + std::strerror(err));
  }
}

}  // namespace tau::cell
