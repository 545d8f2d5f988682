#include "tau/service/config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <vector>

#include "drive_tables.hpp"
#include "tau/canopen/mem_bus.hpp"
#include "tau/canopen/objects.hpp"

namespace tau::service {
namespace {

constexpr std::size_t kArms = 3;

// Keys that an older layout had elsewhere: a file that still uses them is told where they went.
const std::map<std::string, std::string> kMovedKeys = {
    {"can.nodes", "[drives] nodes"},
    {"can.counts_per_rad", "[drives] counts_per_rad"},
    {"can.zero_offset_counts", "[drives] zero_offset_counts"},
    {"can.following_error_window_counts", "[drives] following_error_window_counts"},
    {"can.heartbeat_timeout_ms", "[drives] heartbeat_timeout_ms"},
    {"can.feedback_max_missed_syncs", "[drives] feedback_max_missed_syncs"},
    {"loop.rt_priority", "[rt] priority"},
    {"loop.cpu", "[rt] cpu"},
};

// Every key of the file, once: section, name, where it lives in ServiceConfig, its range and
// one line of documentation. The reader and the writer below both walk this list, so what is
// parsed and what is printed cannot differ. `Config` is ServiceConfig or const ServiceConfig.
// One function per section; visit_keys() walks them in the file's order.
template <class Config, class Visitor>
void visit_can(Config& c, Visitor& v) {
  v.section("can", "the CAN interface and the CANopen master");
  // "mem:NAME" is the in-memory bus with in-process fake drives (README "In-memory CAN bus").
  v.text("interface", c.interface, "SocketCAN interface of the drives' bus");
  v.integer("bitrate", c.master.bitrate, 10'000, 1'000'000,
            "[bit/s] for the bus-load check (refused above 100 %)");
  v.integer("tpdo_timeout_cycles", c.master.tpdo_timeout_cycles, 1, 1000,
            "TPDO1 missing this many SYNCs -> fault");
  v.integer("drive_consumer_timeout_ms", c.master.drive_consumer_timeout_ms, 10, 60000,
            "0x1016 on each drive, watching the master's heartbeat");
  v.integer("sdo_timeout_ms", c.master.sdo_timeout_ms, 10, 10000,
            "per SDO request during start-up");
  v.integer("boot_timeout_ms", c.master.boot_timeout_ms, 100, 600000,
            "wait this long for each drive's boot-up");
  v.flag("drive_sync_supervision", c.master.drive_sync_supervision,
         "write the SYNC period to 0x1006 (the drives time out SYNC)");
}

template <class Config, class Visitor>
void visit_drives(Config& c, Visitor& v) {
  auto& drives = c.master.drives;
  v.section("drives", "the servo drives of arms 1, 2, 3 (CiA 402, cyclic synchronous position)");
  v.per_drive(
      "nodes", drives, [](auto& d) -> auto& { return d.node_id; }, 1, 127,
      "node-IDs of arms 1, 2, 3");
  v.all_drives(
      "counts_per_rad", drives, [](auto& d) -> auto& { return d.scale.counts_per_rad; },
      "drive counts per arm radian (2^20 counts/rev x gear 64 / 2 pi)");
  v.per_drive(
      "zero_offset_counts", drives, [](auto& d) -> auto& { return d.scale.zero_offset_counts; },
      INT32_MIN, INT32_MAX, "drive position at theta = 0, per arm");
  v.all_drives(
      "following_error_window_counts", drives,
      [](auto& d) -> auto& { return d.following_error_window_counts; }, 1, 0xFFFFFFFFLL,
      "0x6065 on each drive");
  v.all_drives(
      "heartbeat_timeout_ms", drives, [](auto& d) -> auto& { return d.heartbeat_timeout_ms; }, 10,
      60000, "the master's consumer time for each drive's heartbeat");
  v.per_drive(
      "vendor_id", drives, [](auto& d) -> auto& { return d.vendor_id; }, 0, 0xFFFFFFFFLL,
      "0x1018:1 each drive must report (checked before anything is written); 0 = any");
  v.per_drive(
      "product_code", drives, [](auto& d) -> auto& { return d.product_code; }, 0, 0xFFFFFFFFLL,
      "0x1018:2 each drive must report; 0 = any");
  v.per_drive(
      "revision", drives, [](auto& d) -> auto& { return d.revision; }, 0, 0xFFFFFFFFLL,
      "0x1018:3 each drive must report; 0 = any");
  v.per_drive(
      "sto_statusword_bit", drives, [](auto& d) -> auto& { return d.sto_statusword_bit; }, -1, 15,
      "the drive's own safe-torque-off bit of 0x6041 (8, 14 or 15, its manual); -1 = none");
  v.integer("feedback_max_missed_syncs", c.bus.feedback_max_missed_syncs, 0, 1000,
            "positions older than this many SYNCs are not used");
  v.number("position_limit_margin_deg", c.position_limit_margin_deg,
           "each drive's own position limits (0x607D) this far outside the joint limits; "
           "negative: not written");
  v.flag("clear_stored_errors", c.master.clear_stored_errors,
         "a drive with 0x1001 set at start-up: clear its 0x1003 history (false: refuse it)");
  v.flag(
      "write_pdo_mapping", c.master.write_pdo_mapping,
      "write the PDO mappings ([drives.N] rpdo1/tpdo1/tpdo2); false: the drives' own must match");
}

template <class Config, class Visitor>
void visit_loop(Config& c, Visitor& v) {
  v.section("loop", "the control loop");
  v.number("rate_hz", c.rate_hz, "cycles per second, 250 .. 1000");
  v.number("following_window_rad", c.controller.following_window_rad,
           "|command - actual| per joint beyond this -> fault");
  v.integer("feedback_loss_cycles", c.controller.feedback_loss_cycles, 1, 1000,
            "cycles in a row without fresh drive feedback -> fault");
  v.number("enable_timeout_s", c.controller.enable_timeout_s,
           "ENABLE must reach Operation enabled within this");
  v.number("fault_reset_timeout_s", c.controller.fault_reset_timeout_s,
           "a FAULT_RESET whose fault is still there after this is answered rejected");
  v.number("max_catch_up_periods", c.controller.max_catch_up_periods,
           "a late cycle advances the motion by its measured time, at most 1 + this periods");
  v.integer("overrun_burst", c.controller.overrun_burst, 0, 64,
            "late cycles (1.5 periods after the one before) among the last 64 that stop the "
            "robot ([stops] overrun_burst); 0 = not supervised");
}

// One line per [stops] key: its categories and why (from the table, tau/loop/stops.hpp).
const char* stop_doc(const loop::StopRule& r) {
  static const std::array<std::string, loop::kStopCauseCount> kDocs = [] {
    std::array<std::string, loop::kStopCauseCount> d;
    for (const loop::StopRule& row : loop::kStopRules) {
      const std::string allowed = loop::allowed_categories(row.allowed);
      d[static_cast<std::size_t>(row.cause)] =
          (allowed.size() == 1 ? "only " : "") + allowed + ": " + row.why;
    }
    return d;
  }();
  return kDocs[static_cast<std::size_t>(r.cause)].c_str();
}

template <class Config, class Visitor>
void visit_stops(Config& c, Visitor& v) {
  v.section("stops",
            "the stop category of each cause (IEC 60204-1): 0 = power off at once, 1 = stop on "
            "the path then power off, 2 = stop on the path and hold (README \"Stop categories\")");
  for (const loop::StopRule& r : loop::kStopRules) {
    v.integer(r.key, c.controller.stops.of[static_cast<std::size_t>(r.cause)], 0, 2, stop_doc(r));
  }
}

template <class Config, class Visitor>
void visit_motion(Config& c, Visitor& v) {
  v.section("motion", "path limits (a MOVE_TO that gives 0 gets the defaults)");
  v.number("default_speed_m_s", c.controller.default_limits.max_speed_m_s, "");
  v.number("default_accel_m_s2", c.controller.default_limits.max_accel_m_s2, "");
  v.number("max_speed_m_s", c.controller.max_limits.max_speed_m_s,
           "a MOVE_TO asking for more is rejected");
  v.number("max_accel_m_s2", c.controller.max_limits.max_accel_m_s2, "");
  v.number("jerk_m_s3", c.controller.default_limits.max_jerk_m_s3,
           "path jerk limit of every move (S-curve profile)");
  v.number("min_speed_m_s", c.controller.min_speed_m_s,
           "a move asking for less speed is rejected (also rad/s for MOVE_JOINTS)");
  v.number("min_accel_m_s2", c.controller.min_accel_m_s2,
           "a move asking for less acceleration is rejected (also rad/s^2)");
  v.number("max_move_duration_s", c.controller.max_move_duration_s,
           "a move planned to take longer is rejected");
  v.number("stop_decel_m_s2", c.controller.stop_decel_m_s2,
           "every stop decelerates with this, whatever the move asked for");
  v.number("stop_jerk_m_s3", c.controller.stop_jerk_m_s3, "jerk limit of every stop");
  v.number("joint_speed_rad_s", c.controller.joint_speed_rad_s,
           "MOVE_JOINTS default speed (when it gives 0)");
  v.number("joint_accel_rad_s2", c.controller.joint_accel_rad_s2,
           "MOVE_JOINTS default acceleration");
  v.number("max_joint_speed_rad_s", c.controller.max_joint_speed_rad_s,
           "MOVE_JOINTS maximum; a setpoint step faster than this -> fault");
  v.number("joint_max_accel_rad_s2", c.controller.joint_max_accel_rad_s2,
           "MOVE_JOINTS maximum acceleration");
  v.number("jog_max_speed_m_s", c.controller.jog_max_speed_m_s, "a faster JOG is rejected");
  v.number("jog_accel_m_s2", c.controller.jog_accel_m_s2, "JOG acceleration and deceleration");
  v.number("jog_max_timeout_s", c.controller.jog_max_timeout_s,
           "the longest timeout a JOG may ask for");
  v.number("stream_delay_s", c.controller.stream_delay_s,
           "streamed setpoints are played this long after the first arrives");
  v.number("stream_max_accel_m_s2", c.controller.stream_max_accel_m_s2,
           "a streamed setpoint accelerating more ends the stream");
  v.number("stream_start_tolerance_m", c.controller.stream_start_tolerance_m,
           "the first streamed setpoint must be this close to the TCP");
  v.number("stream_max_rate_hz", c.controller.stream_max_rate_hz,
           "the highest rate a cell streams at [points/s]; the ring is sized for it");
  v.integer("stream_buffer_points", c.controller.stream_buffer_points, 0, 65536,
            "points the stream ring holds; 0 = 1.5 x stream_delay_s x stream_max_rate_hz + 2");
  v.number("override_rate_per_s", c.controller.override_rate_per_s,
           "how fast a new speed override takes effect (fraction per second)");
}

template <class Config, class Visitor>
void visit_robot(Config& c, Visitor& v) {
  v.section("robot", "the robot's calibration");
  v.text("geometry", c.robot.geometry, "calibrated geometry TOML; empty = the reference tau-ref-1");
  v.text("table", c.robot.table, "compensation table from `tau-calib table`; empty = none");
}

template <class Config, class Visitor>
void visit_dds(Config& c, Visitor& v) {
  v.section("dds",
            "the cell interface (Cyclone DDS; topics <prefix>/command, ../command_reply, "
            "../setpoint, ../heartbeat, ../state, ../event, ../diagnostics)");
  v.integer("domain", c.dds.domain_id, 0, 232, "DDS domain");
  v.integer("robot_id", c.dds.robot_id, 0, 0xFFFFFFFFLL, "the key this controller answers to");
  v.text("topic_prefix", c.dds.topic_prefix, "");
  v.number("state_rate_hz", c.state_rate_hz,
           "state samples per second, 10 .. rate_hz (the state offers a 100 ms deadline)");
  v.integer("link_timeout_ms", c.dds.link_timeout_ms, 0, 60000,
            "the client moving the robot must be heard within this, or the robot stops; 0 = off");
  v.integer("command_buffer", c.dds.command_buffer, 16, 65536,
            "commands the reader holds before the cell's writer blocks");
  v.flag("security", c.dds.security.enabled,
         "DDS Security: authenticated, access-controlled, encrypted (README \"Securing the cell "
         "network\"); the controller refuses to start without its files");
  v.text("security_dir", c.dds.security.dir,
         "ca.pem, governance.p7s, IDENTITY.{pem,key,permissions.p7s} from tools/dds-certs");
  v.text("identity", c.dds.security.identity, "whose certificate and permissions (security_dir)");
}

template <class Config, class Visitor>
void visit_rt(Config& c, Visitor& v) {
  v.section("rt", "the real-time loop thread");
  v.integer("priority", c.rt.fifo_priority, 0, 99, "SCHED_FIFO priority; 0 = do not ask");
  v.integer("cpu", c.rt.cpu, -1, 1023, "pin the loop thread to this CPU; -1 = no pinning");
}

template <class Config, class Visitor>
void visit_recorder(Config& c, Visitor& v) {
  v.section("recorder",
            "the flight recorder: every cycle of the last seconds, written to a CSV file on "
            "every fault and on request (README \"Flight recorder\")");
  v.number("seconds", c.recorder.seconds, "history kept [s], 0 .. 60; 0 = no recorder");
  v.number("after_fault_s", c.recorder.after_fault_s,
           "a fault's recording is made this long after it, 0 .. 5 [s] (shows the stop)");
  v.text("directory", c.recorder.directory,
         "where recordings go (an absolute path); empty = $STATE_DIRECTORY "
         "(systemd StateDirectory=) when set, else /tmp");
  v.integer("keep_files", c.recorder.keep_files, 1, 10000,
            "older recordings (flight-*.csv) beyond this many are removed");
}

template <class Config, class Visitor>
void visit_keys(Config& c, Visitor& v) {
  visit_can(c, v);
  visit_drives(c, v);
  visit_loop(c, v);
  visit_stops(c, v);
  visit_motion(c, v);
  visit_robot(c, v);
  visit_dds(c, v);
  visit_rt(c, v);
  visit_recorder(c, v);
}

// Values given on the command line are parsed with this in front of the argument as their
// source's name (toml::source_region::path), so every message about them names the argument.
constexpr std::string_view kSetOption = "--set ";

std::string where(const std::string& source, const toml::source_region& r) {
  if (r.path && r.path->starts_with(kSetOption)) return *r.path;
  return r.begin.line > 0 ? source + ":" + std::to_string(r.begin.line) : source;
}

// Where the first "[section] key" that a message of validate() names is set in the file (none:
// only defaults are involved, or the message names no key).
toml::source_region line_of_first_key(const toml::table& root, const std::string& message) {
  static const std::regex kKey(R"(\[([a-z]+)\] ([a-z0-9_]+))");
  for (auto it = std::sregex_iterator(message.begin(), message.end(), kKey);
       it != std::sregex_iterator(); ++it) {
    const toml::table* section = root[(*it)[1].str()].as_table();
    const toml::node* key = section != nullptr ? section->get((*it)[2].str()) : nullptr;
    if (key != nullptr) return key->source();
  }
  return {};
}

// Reads the keys of visit_keys() from a parsed file into a ServiceConfig.
class Reader {
 public:
  Reader(const toml::table& root, std::string source) : root_(root), source_(std::move(source)) {}

  void section(const char* name, const char*) {
    section_ = name;
    known_[section_];
  }
  void text(const char* key, std::string& out, const char*) {
    if (const toml::node* n = get(key)) {
      if (!n->is_string()) fail(*n, key, "a string");
      out = *n->value<std::string>();
    }
  }
  void flag(const char* key, bool& out, const char*) {
    if (const toml::node* n = get(key)) {
      if (!n->is_boolean()) fail(*n, key, "true or false");
      out = *n->value<bool>();
    }
  }
  void number(const char* key, double& out, const char*) {
    if (const toml::node* n = get(key)) out = number_of(*n, key);
  }
  template <class Int>
  void integer(const char* key, Int& out, long long lo, long long hi, const char*) {
    if (const toml::node* n = get(key)) out = integer_of<Int>(*n, key, lo, hi);
  }
  /// One value for every drive.
  template <class Drives, class Field>
  void all_drives(const char* key, Drives& drives, Field field, const char*) {
    if (const toml::node* n = get(key)) {
      const auto value = number_of(*n, key);
      for (auto& d : drives) field(d) = value;
    }
  }
  template <class Drives, class Field>
  void all_drives(const char* key, Drives& drives, Field field, long long lo, long long hi,
                  const char*) {
    if (const toml::node* n = get(key)) {
      using Int = std::remove_reference_t<decltype(field(drives[0]))>;
      const Int value = integer_of<Int>(*n, key, lo, hi);
      for (auto& d : drives) field(d) = value;
    }
  }
  /// An array with one value per arm.
  template <class Drives, class Field>
  void per_drive(const char* key, Drives& drives, Field field, long long lo, long long hi,
                 const char*) {
    const toml::node* n = get(key);
    if (n == nullptr) return;
    const toml::array* a = n->as_array();
    if (a == nullptr || a->size() != kArms) fail(*n, key, "an array of three (arms 1, 2, 3)");
    for (std::size_t i = 0; i < kArms; ++i) {
      using Int = std::remove_reference_t<decltype(field(drives[i]))>;
      field(drives[i]) = integer_of<Int>((*a)[i], key, lo, hi);
    }
  }

  /// `key` of [section] was read elsewhere (the per-drive tables).
  void allow(const std::string& section, const std::string& key) { known_[section].insert(key); }

  // Rejects sections and keys that visit_keys() did not name.
  void reject_unknown() const {
    for (const auto& [name, node] : root_) {
      const std::string section(name.str());
      if (!known_.count(section) || !node.is_table()) {
        std::string list;
        for (const auto& [s, keys] : known_) list += (list.empty() ? "[" : ", [") + s + "]";
        throw ConfigError(where(source_, node.source()) + ": unknown section '" + section +
                          "' (expected " + list + ")");
      }
      for (const auto& [key, value] : *node.as_table()) {
        const std::string k(key.str());
        if (known_.at(section).count(k)) continue;
        const auto moved = kMovedKeys.find(section + "." + k);
        throw ConfigError(where(source_, value.source()) + ": unknown key '" + k + "' in [" +
                          section + "]" +
                          (moved != kMovedKeys.end() ? " (it is now " + moved->second + ")" : ""));
      }
    }
  }

 private:
  const toml::node* get(const char* key) {
    known_[section_].insert(key);
    const toml::table* t = root_[section_].as_table();
    return t == nullptr ? nullptr : t->get(key);
  }
  double number_of(const toml::node& n, const char* key) const {
    const auto v = n.value<double>();
    if (!v || !std::isfinite(*v)) fail(n, key, "a finite number");
    return *v;
  }
  template <class Int>
  Int integer_of(const toml::node& n, const char* key, long long lo, long long hi) const {
    // as_integer(): value<long long>() of a float converts it (undefined when out of range).
    const toml::value<std::int64_t>* v = n.as_integer();
    if (v == nullptr || v->get() < lo || v->get() > hi) {
      fail(n, key, "an integer " + std::to_string(lo) + " .. " + std::to_string(hi));
    }
    return static_cast<Int>(v->get());
  }
  [[noreturn]] void fail(const toml::node& n, const char* key, const std::string& expected) const {
    throw ConfigError(where(source_, n.source()) + ": [" + section_ + "] " + key + " must be " +
                      expected);
  }

  const toml::table& root_;
  std::string source_;
  std::string section_;
  std::map<std::string, std::set<std::string>> known_;
};

// Writes the keys of visit_keys() as TOML, one documented line each.
class Writer {
 public:
  void section(const char* name, const char* doc) {
    if (!out_.str().empty()) out_ << "\n";
    out_ << "[" << name << "]  # " << doc << "\n";
  }
  void text(const char* key, const std::string& value, const char* doc) {
    line(key, toml::value<std::string>(value), doc);
  }
  void flag(const char* key, bool value, const char* doc) {
    line(key, toml::value<bool>(value), doc);
  }
  void number(const char* key, double value, const char* doc) {
    line(key, toml::value<double>(value), doc);
  }
  template <class Int>
  void integer(const char* key, Int value, long long, long long, const char* doc) {
    line(key, toml::value<std::int64_t>(static_cast<std::int64_t>(value)), doc);
  }
  template <class Drives, class Field>
  void all_drives(const char* key, const Drives& drives, Field field, const char* doc) {
    number(key, field(drives[0]), doc);
  }
  template <class Drives, class Field>
  void all_drives(const char* key, const Drives& drives, Field field, long long, long long,
                  const char* doc) {
    integer(key, field(drives[0]), 0, 0, doc);
  }
  template <class Drives, class Field>
  void per_drive(const char* key, const Drives& drives, Field field, long long, long long,
                 const char* doc) {
    toml::array a;
    for (std::size_t i = 0; i < kArms; ++i) {
      a.push_back(static_cast<std::int64_t>(field(drives[i])));
    }
    line(key, a, doc);
  }

  [[nodiscard]] std::string str() const { return out_.str(); }

 private:
  template <class Value>
  void line(const char* key, const Value& value, const char* doc) {
    std::ostringstream v;
    v << key << " = " << value;
    std::string s = v.str();
    if (*doc != '\0') {
      s.resize(std::max<std::size_t>(s.size() + 1, 40), ' ');
      s += std::string("# ") + doc;
    }
    out_ << s << "\n";
  }

  std::ostringstream out_;
};

// One --set argument, split: [section] key and its value (the only key of `value`, "v", whose
// source is named "--set ARGUMENT").
struct Override {
  std::string section;
  std::string key;
  toml::table value;
};

// VALUE as TOML; text that is not a TOML value and does not begin like one (a quote, '[', '{')
// is the string as written, so `--set can.interface=vcan1` needs no quotes.
toml::table parse_override_value(const std::string& text, const std::string& name) {
  try {
    toml::table t = toml::parse("v = " + text, name);
    if (t.size() != 1) throw ConfigError(name + ": VALUE must be one TOML value");
    return t;
  } catch (const toml::parse_error& e) {
    if (!text.empty() && std::string_view("\"'[{").find(text.front()) != std::string_view::npos) {
      throw ConfigError(name + ": '" + text + "' is not a TOML value (" +
                        std::string(e.description()) + ")");
    }
  }
  std::ostringstream quoted;
  quoted << toml::value<std::string>(text);
  try {
    return toml::parse("v = " + quoted.str(), name);
  } catch (const toml::parse_error& e) {  // not expected: toml++ printed it
    throw ConfigError(name + ": '" + text + "' is not a TOML string (" +
                      std::string(e.description()) + ")");
  }
}

// "SECTION.KEY=VALUE" into its parts. Throws ConfigError "--set ARGUMENT: reason".
Override split_override(std::string_view argument) {
  const std::string name = std::string(kSetOption) + std::string(argument);
  const std::size_t eq = argument.find('=');
  const std::size_t dot = argument.substr(0, eq).find('.');
  if (eq == std::string_view::npos || dot == std::string_view::npos || dot == 0 || dot + 1 == eq) {
    throw ConfigError(name + ": expected SECTION.KEY=VALUE (e.g. loop.rate_hz=500)");
  }
  return {std::string(argument.substr(0, dot)), std::string(argument.substr(dot + 1, eq - dot - 1)),
          parse_override_value(std::string(argument.substr(eq + 1)), name)};
}

// Puts the override's value into the parsed file, over the file's own. A section the file has
// as something else than a table is left to Reader::reject_unknown() to report.
void insert_override(toml::table& root, Override o) {
  if (!root.contains(o.section)) root.insert(o.section, toml::table{});
  if (toml::table* section = root[o.section].as_table()) {
    section->insert_or_assign(o.key, std::move(*o.value.get("v")));
  }
}

// Runs a component's own validation, naming the section(s) its settings come from.
template <class Check>
void component(const char* sections, Check check) {
  try {
    check();
  } catch (const std::exception& e) {
    throw ConfigError(std::string(sections) + " " + e.what());
  }
}

}  // namespace

ServiceConfig::ServiceConfig() {
  master.drives.resize(kArms);
  for (std::size_t i = 0; i < kArms; ++i) {
    master.drives[i].node_id = static_cast<std::uint8_t>(i + 1);
  }
  rt.fifo_priority = 80;
  apply_rates();
}

std::size_t RecorderConfig::capacity(double rate_hz) const noexcept {
  return static_cast<std::size_t>(std::llround(seconds * rate_hz));
}

std::size_t RecorderConfig::after_fault_cycles(double rate_hz) const noexcept {
  return static_cast<std::size_t>(std::llround(after_fault_s * rate_hz));
}

void ServiceConfig::apply_rates() {
  if (!(rate_hz > 0.0) || !(state_rate_hz > 0.0)) return;  // validate() names the key
  const double period_ns = std::round(1e9 / rate_hz);
  master.cycle_period_ns = static_cast<std::int64_t>(period_ns);
  controller.period_s = period_ns * 1e-9;
  controller.snapshot_every = std::max(1, static_cast<int>(std::lround(rate_hz / state_rate_hz)));
}

namespace {

// [recorder]: the history, the post-fault window and the folder.
void validate_recorder(const RecorderConfig& rec, double rate_hz) {
  auto bad = [](const std::string& what) { throw ConfigError(what); };
  if (!(rec.seconds >= 0.0 && rec.seconds <= 60.0)) bad("[recorder] seconds must be 0 .. 60");
  if (rec.seconds > 0.0 && rec.capacity(rate_hz) < 2) {
    bad("[recorder] seconds must keep at least 2 cycles (or be 0: no recorder)");
  }
  if (!(rec.after_fault_s >= 0.0 && rec.after_fault_s <= 5.0 &&
        (rec.seconds == 0.0 || rec.after_fault_s < rec.seconds))) {
    bad("[recorder] after_fault_s must be 0 .. 5 and below seconds");
  }
  if (!rec.directory.empty() && rec.directory.front() != '/') {
    bad("[recorder] directory must be an absolute path");
  }
}

}  // namespace

void validate(const ServiceConfig& c) {
  auto bad = [](const std::string& what) { throw ConfigError(what); };
  // The service's own: the product's envelope and what spans components.
  if (canopen::is_mem_bus(c.interface)) {
    if (c.interface.size() == canopen::kMemBusPrefix.size()) {
      bad("[can] interface \"mem:\" needs a bus name after \"mem:\" (e.g. \"mem:cell\")");
    }
  } else if (c.interface.empty() || c.interface.size() >= 16) {
    bad("[can] interface must be 1..15 characters (a SocketCAN interface) or \"mem:NAME\"");
  }
  if (c.master.drives.size() != kArms) {
    bad("[drives] nodes must list three node-IDs (arms 1, 2, 3)");
  }
  std::set<std::uint8_t> seen;
  for (const auto& d : c.master.drives) {
    if (!seen.insert(d.node_id).second) {
      bad("[drives] nodes: node-ID " + std::to_string(d.node_id) + " appears twice");
    }
  }
  if (!(c.rate_hz >= 250.0 && c.rate_hz <= 1000.0)) bad("[loop] rate_hz must be 250 .. 1000");
  if (std::abs(std::round(1e9 / c.rate_hz) - 1e9 / c.rate_hz) > 1e-6 ||
      c.master.cycle_period_ns % 1000 != 0) {
    bad("[loop] rate_hz must give a whole number of microseconds per cycle");
  }
  if (!(c.position_limit_margin_deg <= 30.0)) {
    bad("[drives] position_limit_margin_deg must be at most 30 (negative: no limits written)");
  }
  for (std::size_t i = 0; i < c.master.drives.size() && c.position_limit_margin_deg >= 0.0; ++i) {
    for (const canopen::ParameterWrite& p : c.master.drives[i].parameters) {
      if (p.index != canopen::od::kSoftwarePositionLimit) continue;
      bad("[drives." + std::to_string(i + 1) + "] 0x607D:" + std::to_string(p.subindex) + " (" +
          p.origin +
          ") sets a position limit, and the master writes each drive's position limits from "
          "the joint limits ([drives] position_limit_margin_deg): remove it, or set "
          "position_limit_margin_deg negative to keep the drive's own");
    }
  }
  if (c.bus.feedback_max_missed_syncs >= c.master.tpdo_timeout_cycles) {
    bad("[drives] feedback_max_missed_syncs must be below [can] tpdo_timeout_cycles");
  }
  if (!(c.controller.enable_timeout_s > 0.0 && c.controller.enable_timeout_s <= 60.0)) {
    bad("[loop] enable_timeout_s must be in (0, 60]");
  }
  if (!(c.controller.following_window_rad > 0.0 && c.controller.following_window_rad < 0.5)) {
    bad("[loop] following_window_rad must be in (0, 0.5)");
  }
  const motion::PathLimits& dflt = c.controller.default_limits;
  const motion::PathLimits& max = c.controller.max_limits;
  if (!(dflt.max_speed_m_s > 0 && dflt.max_accel_m_s2 > 0 && max.max_speed_m_s > 0 &&
        max.max_accel_m_s2 > 0)) {
    bad("[motion] speeds and accelerations must be positive");
  }
  if (dflt.max_speed_m_s > max.max_speed_m_s || dflt.max_accel_m_s2 > max.max_accel_m_s2) {
    bad("[motion] the defaults must not exceed max_speed_m_s / max_accel_m_s2");
  }
  if (max.max_speed_m_s > 2.0 || max.max_accel_m_s2 > 20.0) {
    bad("[motion] max_speed_m_s ≤ 2 and max_accel_m_s2 ≤ 20 (the drives' envelope)");
  }
  if (!(dflt.max_jerk_m_s3 >= 1.0 && dflt.max_jerk_m_s3 <= 10000.0)) {
    bad("[motion] jerk_m_s3 must be 1 .. 10000 (m/s³; 10000 is close to no jerk limit)");
  }
  if (!(c.state_rate_hz >= 10.0 && c.state_rate_hz <= c.rate_hz)) {
    bad("[dds] state_rate_hz must be 10 .. [loop] rate_hz (the state topic offers a 100 ms "
        "deadline)");
  }
  validate_recorder(c.recorder, c.rate_hz);
  // Each component's own checks, the same its constructor makes.
  component("[can]/[drives]:", [&] { canopen::validate(c.master); });
  component("[loop]/[motion]/[stops]:", [&] { loop::validate(c.controller); });
  component("[dds]:", [&] { dds::validate(c.dds); });
  component("[rt]:", [&] { loop::validate(c.rt); });
}

void check_override(std::string_view argument) {
  toml::table root;
  insert_override(root, split_override(argument));
  ServiceConfig c;
  Reader r(root, std::string(kSetOption) + std::string(argument));
  visit_keys(c, r);
  r.reject_unknown();
}

ServiceConfig parse_config(std::string_view text, const std::string& source_name,
                           const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(text, source_name);
  } catch (const toml::parse_error& e) {
    throw ConfigError(where(source_name, e.source()) + ": " + std::string(e.description()));
  }
  for (const std::string& o : overrides) {
    check_override(o);  // on its own first: a [drives.N] table is not one of its keys
    insert_override(root, split_override(o));
  }
  ServiceConfig c;
  Reader r(root, source_name);
  visit_keys(c, r);
  const detail::DriveTables tables = detail::read_drive_tables(root, source_name, c);
  for (const std::string& key : tables.keys) r.allow("drives", key);
  r.reject_unknown();
  c.apply_rates();
  detail::apply_drive_files(tables, c);
  try {
    validate(c);
  } catch (const ConfigError& e) {
    throw ConfigError(where(source_name, line_of_first_key(root, e.what())) + ": " + e.what());
  }
  return c;
}

ServiceConfig load_config(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open the configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_config(text.str(), path, overrides);
}

std::string print_config(const ServiceConfig& config) {
  Writer w;
  visit_keys(config, w);
  return w.str() + detail::print_drive_tables(config);
}

}  // namespace tau::service
