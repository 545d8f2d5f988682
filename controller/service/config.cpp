#include "tau/service/config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace tau::service {
namespace {

std::string where(const std::string& source, const toml::source_region& r) {
  return r.begin.line > 0 ? source + ":" + std::to_string(r.begin.line) : source;
}

class Reader {
 public:
  Reader(const toml::table& root, std::string source) : root_(root), source_(std::move(source)) {
    static const std::set<std::string> kSections = {"can", "loop", "robot", "motion", "dds"};
    for (const auto& [key, node] : root_) {
      if (!kSections.count(std::string(key.str())) || !node.is_table()) {
        throw ConfigError(where(source_, node.source()) + ": unknown section '" +
                          std::string(key.str()) + "' (expected [can], [loop], [robot], " +
                          "[motion] or [dds])");
      }
    }
  }

  // Marks `key` of `section` as known and returns its node (null when absent).
  const toml::node* get(const char* section, const char* key) {
    known_[section].insert(key);
    const toml::table* t = root_[section].as_table();
    return t == nullptr ? nullptr : t->get(key);
  }

  void number(const char* section, const char* key, double& out) {
    if (const toml::node* n = get(section, key)) {
      const auto v = n->value<double>();
      if (!v || !std::isfinite(*v)) fail(*n, section, key, "a finite number");
      out = *v;
    }
  }
  template <class Int>
  void integer(const char* section, const char* key, Int& out, long long lo, long long hi) {
    if (const toml::node* n = get(section, key)) {
      const auto v = n->value<long long>();
      if (!n->is_integer() || !v || *v < lo || *v > hi) {
        fail(*n, section, key, "an integer " + std::to_string(lo) + ".." + std::to_string(hi));
      }
      out = static_cast<Int>(*v);
    }
  }
  void string(const char* section, const char* key, std::string& out) {
    if (const toml::node* n = get(section, key)) {
      if (!n->is_string()) fail(*n, section, key, "a string");
      out = *n->value<std::string>();
    }
  }
  const toml::array* array(const char* section, const char* key) {
    const toml::node* n = get(section, key);
    if (n == nullptr) return nullptr;
    if (!n->is_array()) fail(*n, section, key, "an array");
    return n->as_array();
  }

  [[noreturn]] void fail(const toml::node& n, const char* section, const char* key,
                         const std::string& expected) const {
    throw ConfigError(where(source_, n.source()) + ": [" + section + "] " + key + " must be " +
                      expected);
  }

  void reject_unknown() const {
    for (const auto& [section, node] : root_) {
      const auto& known = known_.at(std::string(section.str()));
      for (const auto& [key, value] : *node.as_table()) {
        if (!known.count(std::string(key.str()))) {
          throw ConfigError(where(source_, value.source()) + ": unknown key '" +
                            std::string(key.str()) + "' in [" + std::string(section.str()) + "]");
        }
      }
    }
  }

  std::map<std::string, std::set<std::string>> known_{
      {"can", {}}, {"loop", {}}, {"robot", {}}, {"motion", {}}, {"dds", {}}};

 private:
  const toml::table& root_;
  std::string source_;
};

}  // namespace

void validate(const ServiceConfig& c) {
  auto bad = [](const std::string& what) { throw ConfigError(what); };
  if (c.interface.empty() || c.interface.size() >= 16) bad("[can] interface must be 1..15 characters");
  if (c.nodes.size() != 3) bad("[can] nodes must list exactly three node-IDs (arms 1, 2, 3)");
  std::set<std::uint8_t> seen;
  for (auto n : c.nodes) {
    if (n < 1 || n > 127) bad("[can] nodes: node-IDs are 1..127");
    if (!seen.insert(n).second) bad("[can] nodes: node-ID " + std::to_string(n) + " appears twice");
  }
  if (!(c.counts_per_rad >= 1e3 && c.counts_per_rad <= 1e10)) {
    bad("[can] counts_per_rad must be 1e3 .. 1e10");
  }
  if (!(c.rate_hz >= 250.0 && c.rate_hz <= 1000.0)) bad("[loop] rate_hz must be 250 .. 1000");
  if (std::abs(std::round(1e9 / c.rate_hz) - 1e9 / c.rate_hz) > 1e-6) {
    bad("[loop] rate_hz must give a whole number of nanoseconds per cycle");
  }
  if (c.feedback_max_missed_syncs >= c.tpdo_timeout_cycles) {
    bad("[can] feedback_max_missed_syncs must be below tpdo_timeout_cycles");
  }
  if (!(c.enable_timeout_s > 0.0 && c.enable_timeout_s <= 60.0)) {
    bad("[loop] enable_timeout_s must be in (0, 60]");
  }
  if (c.rt_priority < 0 || c.rt_priority > 99) bad("[loop] rt_priority must be 0 .. 99");
  if (!(c.following_window_rad > 0.0 && c.following_window_rad < 0.5)) {
    bad("[loop] following_window_rad must be in (0, 0.5)");
  }
  if (!(c.default_speed_m_s > 0 && c.default_accel_m_s2 > 0 && c.max_speed_m_s > 0 &&
        c.max_accel_m_s2 > 0)) {
    bad("[motion] speeds and accelerations must be positive");
  }
  if (c.default_speed_m_s > c.max_speed_m_s || c.default_accel_m_s2 > c.max_accel_m_s2) {
    bad("[motion] the defaults must not exceed max_speed_m_s / max_accel_m_s2");
  }
  if (c.max_speed_m_s > 2.0 || c.max_accel_m_s2 > 20.0) {
    bad("[motion] max_speed_m_s ≤ 2 and max_accel_m_s2 ≤ 20 (the drives' envelope)");
  }
  if (!(c.jerk_m_s3 >= 1.0 && c.jerk_m_s3 <= 10000.0)) {
    bad("[motion] jerk_m_s3 must be 1 .. 10000 (m/s³; 10000 is close to no jerk limit)");
  }
  if (!(c.state_rate_hz >= 1.0 && c.state_rate_hz <= c.rate_hz)) {
    bad("[dds] state_rate_hz must be 1 .. [loop] rate_hz");
  }
  if (c.topic_prefix.empty()) bad("[dds] topic_prefix must not be empty");
}

ServiceConfig parse_config(std::string_view text, const std::string& source_name) {
  toml::table root;
  try {
    root = toml::parse(text, source_name);
  } catch (const toml::parse_error& e) {
    throw ConfigError(where(source_name, e.source()) + ": " + std::string(e.description()));
  }
  ServiceConfig c;
  Reader r(root, source_name);
  r.string("can", "interface", c.interface);
  r.integer("can", "bitrate", c.bitrate, 10'000, 1'000'000);
  if (const toml::array* a = r.array("can", "nodes")) {
    c.nodes.clear();
    for (const auto& n : *a) {
      const auto v = n.value<long long>();
      if (!n.is_integer() || !v || *v < 1 || *v > 127) {
        throw ConfigError(where(source_name, n.source()) + ": [can] nodes: node-IDs are 1..127");
      }
      c.nodes.push_back(static_cast<std::uint8_t>(*v));
    }
  }
  r.number("can", "counts_per_rad", c.counts_per_rad);
  if (const toml::array* a = r.array("can", "zero_offset_counts")) {
    if (a->size() != 3) {
      throw ConfigError(where(source_name, a->source()) +
                        ": [can] zero_offset_counts must have three entries");
    }
    for (std::size_t i = 0; i < 3; ++i) {
      const auto v = (*a)[i].value<long long>();
      if (!(*a)[i].is_integer() || !v || *v < INT32_MIN || *v > INT32_MAX) {
        throw ConfigError(where(source_name, (*a)[i].source()) +
                          ": [can] zero_offset_counts entries are 32-bit integers");
      }
      c.zero_offset_counts[i] = static_cast<std::int32_t>(*v);
    }
  }
  r.integer("can", "following_error_window_counts", c.following_error_window_counts, 1,
            0xFFFFFFFFLL);
  r.integer("can", "tpdo_timeout_cycles", c.tpdo_timeout_cycles, 1, 1000);
  r.integer("can", "feedback_max_missed_syncs", c.feedback_max_missed_syncs, 0, 1000);
  r.integer("can", "heartbeat_timeout_ms", c.heartbeat_timeout_ms, 10, 60000);
  r.integer("can", "drive_consumer_timeout_ms", c.drive_consumer_timeout_ms, 10, 60000);
  r.integer("can", "sdo_timeout_ms", c.sdo_timeout_ms, 10, 10000);
  r.integer("can", "boot_timeout_ms", c.boot_timeout_ms, 100, 600000);
  if (const toml::node* n = r.get("can", "drive_sync_supervision")) {
    if (!n->is_boolean()) r.fail(*n, "can", "drive_sync_supervision", "true or false");
    c.drive_sync_supervision = *n->value<bool>();
  }
  r.number("loop", "rate_hz", c.rate_hz);
  r.integer("loop", "rt_priority", c.rt_priority, 0, 99);
  r.integer("loop", "cpu", c.cpu, -1, 1023);
  r.number("loop", "following_window_rad", c.following_window_rad);
  r.integer("loop", "feedback_loss_cycles", c.feedback_loss_cycles, 1, 1000);
  r.number("loop", "enable_timeout_s", c.enable_timeout_s);
  r.string("robot", "geometry", c.geometry);
  r.string("robot", "table", c.table);
  r.number("motion", "default_speed_m_s", c.default_speed_m_s);
  r.number("motion", "default_accel_m_s2", c.default_accel_m_s2);
  r.number("motion", "max_speed_m_s", c.max_speed_m_s);
  r.number("motion", "max_accel_m_s2", c.max_accel_m_s2);
  r.number("motion", "jerk_m_s3", c.jerk_m_s3);
  r.integer("dds", "domain", c.domain, 0, 232);
  r.integer("dds", "robot_id", c.robot_id, 0, 0xFFFFFFFFLL);
  r.string("dds", "topic_prefix", c.topic_prefix);
  r.number("dds", "state_rate_hz", c.state_rate_hz);
  r.reject_unknown();
  try {
    validate(c);
  } catch (const ConfigError& e) {
    throw ConfigError(source_name + ": " + e.what());
  }
  return c;
}

ServiceConfig load_config(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open the configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_config(text.str(), path);
}

}  // namespace tau::service
